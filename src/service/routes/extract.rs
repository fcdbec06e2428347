//! Extractors whose rejections are problem+json ([`ServiceError`]): JSON bodies, queries,
//! path ids and multipart forms read into typed structs.

use std::collections::HashMap;

use axum::body::Bytes;
use axum::extract::{FromRequest, FromRequestParts, Multipart, Request};
use axum::http::request::Parts;
use serde::Deserialize;
use utoipa::IntoParams;

use crate::service::error::ServiceError;
use crate::service::resources::{MAX_MODEL_NAME_CHARS, ResourceId, check_model_name};
use crate::service::store::PageSpec;

/// A JSON body (`axum::Json`): 415 without a JSON content type, 413 over the limit, 422 for
/// JSON of the wrong shape, 400 for text that is not JSON.
#[derive(FromRequest)]
#[from_request(via(axum::Json), rejection(ServiceError))]
pub struct Json<T>(pub T);

/// A query string (`axum::extract::Query`): 400 naming what does not parse.
#[derive(FromRequestParts)]
#[from_request(via(axum::extract::Query), rejection(ServiceError))]
pub struct Query<T>(pub T);

/// A path parameter (`axum::extract::Path`).
#[derive(FromRequestParts)]
#[from_request(via(axum::extract::Path), rejection(ServiceError))]
pub struct Path<T>(pub T);

/// A resource id from the URL path (`{id}`): text that is no id of its kind names nothing,
/// so it is a 404 like an unknown id.
pub struct Id<T>(pub T);

impl<S: Send + Sync, T: ResourceId> FromRequestParts<S> for Id<T> {
    type Rejection = ServiceError;

    async fn from_request_parts(parts: &mut Parts, state: &S) -> Result<Self, ServiceError> {
        let Path(text) = Path::<String>::from_request_parts(parts, state).await?;
        T::parse(&text).map(Id).ok_or_else(|| ServiceError::not_found::<T>(text))
    }
}

/// A `multipart/form-data` body (`axum::extract::Multipart`): 415 for any other.
#[derive(FromRequest)]
#[from_request(rejection(ServiceError))]
struct MultipartBody(Multipart);

/// A form type: the fields it accepts, and how it is built from them.
pub trait FromFields: Sized {
    /// The field names a client may send.
    const FIELDS: &'static [&'static str];
    /// Those of [`Self::FIELDS`] a client may send more than once, with how many times at
    /// most (read with [`Fields::all`]).
    const REPEATABLE: &'static [(&'static str, usize)] = &[];
    /// The form from its fields (each given at most once, none unknown).
    fn from_fields(fields: Fields) -> Result<Self, ServiceError>;
}

/// A multipart form read into `T`: 400 for an unknown, repeated or missing field.
pub struct Form<T>(pub T);

impl<S: Send + Sync, T: FromFields> FromRequest<S> for Form<T> {
    type Rejection = ServiceError;

    async fn from_request(req: Request, state: &S) -> Result<Self, ServiceError> {
        let content_type = req.headers().get(axum::http::header::CONTENT_TYPE);
        let given = content_type.map(|v| String::from_utf8_lossy(v.as_bytes()).into_owned());
        if !given.as_deref().is_some_and(|t| {
            t.trim_start().get(..19).is_some_and(|m| m.eq_ignore_ascii_case("multipart/form-data"))
        }) {
            return Err(ServiceError::unsupported_form(given.as_deref()));
        }
        let MultipartBody(multipart) = MultipartBody::from_request(req, state).await?;
        T::from_fields(Fields::read(multipart, T::FIELDS, T::REPEATABLE).await?).map(Form)
    }
}

/// A multipart body's fields by name, each with its values in the order sent, and the
/// file name of each field's first value when it came with one.
pub struct Fields {
    values: HashMap<String, Vec<Bytes>>,
    file_names: HashMap<String, String>,
}

impl Fields {
    /// Reads every field (only those `allowed`; each at most once unless `repeatable` says
    /// how many times).
    async fn read(
        mut multipart: Multipart,
        allowed: &[&str],
        repeatable: &[(&str, usize)],
    ) -> Result<Self, ServiceError> {
        let mut out: HashMap<String, Vec<Bytes>> = HashMap::new();
        let mut file_names = HashMap::new();
        let mut refused = None;
        while let Some(field) = multipart.next_field().await? {
            let name = field.name().unwrap_or_default().to_string();
            if let Some(file_name) = field.file_name()
                && !file_names.contains_key(&name)
            {
                file_names.insert(name.clone(), file_name.to_string());
            }
            let data = field.bytes().await?;
            // A refused field still has its data read, so the client gets its answer after
            // sending the whole body, on a connection that stays usable.
            if refused.is_some() {
                continue;
            }
            if !allowed.contains(&name.as_str()) {
                refused = Some(ServiceError::BadRequest(format!(
                    "unknown form field `{name}` (fields: {})",
                    allowed.join(", ")
                )));
            } else {
                let most = repeatable.iter().find(|(n, _)| *n == name).map_or(1, |(_, most)| *most);
                let values = out.entry(name.clone()).or_default();
                values.push(data);
                if values.len() > most {
                    refused = Some(ServiceError::BadRequest(if most == 1 {
                        format!("form field `{name}` is given twice")
                    } else {
                        format!("form field `{name}` is given more than {most} times")
                    }));
                }
            }
        }
        match refused {
            Some(e) => Err(e),
            None => Ok(Fields { values: out, file_names }),
        }
    }

    /// The file name a field's part came with, checked as a label: its last path component
    /// (browsers send the base name; others may send a path), 422 when it is no name a list
    /// can show ([`check_model_name`]'s rules).
    pub fn file_name(&self, name: &str) -> Result<Option<String>, ServiceError> {
        let Some(given) = self.file_names.get(name) else { return Ok(None) };
        let base = given.rsplit(['/', '\\']).next().unwrap_or_default();
        if base.trim().is_empty() {
            return Ok(None);
        }
        // A long name is shortened rather than refused: it only labels the upload.
        let base: String = base.chars().take(MAX_MODEL_NAME_CHARS).collect();
        check_model_name(&base).map(Some).map_err(|why| {
            ServiceError::Invalid(format!("the file name of form field `{name}`: {why}"))
        })
    }

    /// A field's bytes, if given (its first value).
    pub fn bytes(&mut self, name: &str) -> Option<Bytes> {
        self.values.remove(name).and_then(|values| values.into_iter().next())
    }

    /// Every value of a repeatable field, in the order sent.
    pub fn all(&mut self, name: &str) -> Vec<Bytes> {
        self.values.remove(name).unwrap_or_default()
    }

    /// A field's bytes; 400 when missing.
    pub fn required(&mut self, name: &str) -> Result<Bytes, ServiceError> {
        self.bytes(name)
            .ok_or_else(|| ServiceError::BadRequest(format!("missing form field `{name}`")))
    }

    /// A text field, if given; 422 when it is not UTF-8.
    pub fn text(&mut self, name: &str) -> Result<Option<String>, ServiceError> {
        self.bytes(name)
            .map(|b| {
                String::from_utf8(b.to_vec()).map_err(|_| {
                    ServiceError::Invalid(format!("form field `{name}` is not UTF-8 text"))
                })
            })
            .transpose()
    }
}

/// Lists' page size when `limit` is not given.
const DEFAULT_LIMIT: i64 = 20;
/// Lists' largest page.
const MAX_LIMIT: i64 = 100;

/// Paging of a list: `limit`, the `cursor` a previous page returned, and the `order`.
#[derive(Deserialize, IntoParams)]
#[serde(deny_unknown_fields)]
#[into_params(parameter_in = Query)]
pub struct PageQuery {
    /// Items per page.
    #[param(minimum = 1, maximum = 100, default = 20)]
    pub limit: Option<i64>,
    /// The `next_cursor` of the previous page (of the same `order`).
    pub cursor: Option<String>,
    /// `asc`: oldest first (the default); `desc`: newest first.
    #[param(value_type = Option<ListOrder>, default = "asc")]
    pub order: Option<String>,
}

/// The order of a list, by when its items were created.
// For the OpenAPI document only: `paging` reads the parameter.
#[allow(dead_code)]
#[derive(utoipa::ToSchema)]
#[schema(rename_all = "lowercase")]
pub enum ListOrder {
    /// Oldest first.
    Asc,
    /// Newest first.
    Desc,
}

/// The page the store reads: from the `limit`, `cursor` and `order` parameters (400 naming
/// the one that is wrong).
pub fn paging(
    limit: Option<i64>,
    cursor: Option<&str>,
    order: Option<&str>,
) -> Result<PageSpec, ServiceError> {
    let limit = limit.unwrap_or(DEFAULT_LIMIT);
    if !(1..=MAX_LIMIT).contains(&limit) {
        return Err(ServiceError::BadRequest(format!("limit {limit}: must be in 1..={MAX_LIMIT}")));
    }
    let newest_first = match order {
        None | Some("asc") => false,
        Some("desc") => true,
        Some(other) => {
            return Err(ServiceError::BadRequest(format!(
                "order `{other}`: must be asc (oldest first) or desc (newest first)"
            )));
        }
    };
    let cursor = cursor
        .map(|c| {
            c.parse::<i64>().ok().filter(|&n| n >= 0).ok_or_else(|| {
                ServiceError::BadRequest(format!("cursor `{c}`: not a cursor this server returned"))
            })
        })
        .transpose()?;
    Ok(PageSpec { cursor, limit, newest_first })
}

impl PageQuery {
    /// The page for the store.
    pub fn paging(&self) -> Result<PageSpec, ServiceError> {
        paging(self.limit, self.cursor.as_deref(), self.order.as_deref())
    }
}

/// A form's mesh: an uploaded OBJ (`mesh`) or a stored one (`mesh_id`), exactly one of them.
pub enum MeshField {
    /// The `mesh` part's bytes.
    Upload(Bytes),
    /// The `mesh_id` field, as given.
    Stored(String),
}

impl MeshField {
    /// The one of `mesh` and `mesh_id` the form gives (400 for both or neither).
    pub fn from_parts(mesh: Option<Bytes>, mesh_id: Option<String>) -> Result<Self, ServiceError> {
        match (mesh, mesh_id) {
            (Some(_), Some(_)) => {
                Err(ServiceError::BadRequest("give either `mesh` or `mesh_id`, not both".into()))
            }
            (None, None) => Err(ServiceError::BadRequest(
                "missing form field `mesh` (an OBJ file) or `mesh_id`".into(),
            )),
            (Some(obj), None) => Ok(MeshField::Upload(obj)),
            (None, Some(id)) => Ok(MeshField::Stored(id)),
        }
    }
}
