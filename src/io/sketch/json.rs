//! Stroke JSON (`{"image": …, "strokes": [{"points": …}]}`) and DifferSketching
//! (`{"strokes": [{"path": …}]}`): one streaming serde reader for both, since they differ
//! in one key. Strokes and points are counted against the limits while they are read, and
//! every error names the stroke and point.

use std::cell::{Cell, RefCell};
use std::fmt;

use glam::DVec2;
use serde::de::{self, DeserializeSeed, Deserializer, IgnoredAny, MapAccess, SeqAccess, Visitor};
use serde_json::Value;

use super::builder::Builder;
use super::{MAX_COORDINATE_PX, Sketch, SketchError, SketchLimits, SketchReport};
use crate::io::camera::{ImageSize, MAX_IMAGE_SIDE_PX};

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) enum Flavor {
    Strokes,
    Differ,
    /// Decided by the first stroke's key (`points` or `path`).
    Auto,
}

/// Where the reader is, to name the value an error is about.
#[derive(Debug, Clone, Copy)]
enum Where {
    Top,
    Image,
    Strokes,
    Stroke(usize),
    Points(usize),
    Point(usize, usize),
}

struct JsonReader<'l> {
    builder: RefCell<Builder<'l>>,
    flavor: Cell<Flavor>,
    at: Cell<Where>,
    image: RefCell<Option<Value>>,
    /// The error a visitor stopped on; serde only carries its message.
    failure: RefCell<Option<SketchError>>,
}

impl JsonReader<'_> {
    fn fail<E: de::Error>(&self, error: SketchError) -> E {
        let message = error.to_string();
        *self.failure.borrow_mut() = Some(error);
        E::custom(message)
    }

    fn field(&self, at: Where) -> String {
        let key = match self.flavor.get() {
            Flavor::Differ => "path",
            _ => "points",
        };
        match at {
            Where::Top => "sketch".into(),
            Where::Image => "image".into(),
            Where::Strokes => "strokes".into(),
            Where::Stroke(i) => format!("strokes[{i}]"),
            Where::Points(i) => format!("strokes[{i}].{key}"),
            Where::Point(i, j) => format!("strokes[{i}].{key}[{j}]"),
        }
    }

    fn not_a_sketch(&self, reason: &str) -> SketchError {
        SketchError::UnknownFormat { what: "sketch".into(), reason: reason.into() }
    }

    /// Turns serde_json's error into ours, with the stroke and point it happened at.
    fn error(&self, e: serde_json::Error, data: &[u8]) -> SketchError {
        if let Some(failure) = self.failure.borrow_mut().take() {
            return failure;
        }
        let at = self.at.get();
        if let Where::Point(stroke, point) = at {
            // serde_json rejects numbers beyond f64 (`1e999`) as a syntax error.
            if e.to_string().starts_with("number out of range") {
                let value =
                    literal_at(data, e.line(), e.column()).unwrap_or_else(|| "beyond f64".into());
                return SketchError::NonFinite { stroke, point, value };
            }
        }
        match e.classify() {
            serde_json::error::Category::Data => match (at, self.flavor.get()) {
                (Where::Top, Flavor::Auto) => {
                    self.not_a_sketch("the JSON is not an object with a `strokes` array")
                }
                _ => SketchError::JsonField { field: self.field(at), reason: e.to_string() },
            },
            _ => SketchError::Json(e),
        }
    }
}

/// The number literal that ends at (`line`, `column`), as serde_json reports positions (from
/// 1, columns in bytes, on the number's last byte).
fn literal_at(data: &[u8], line: usize, column: usize) -> Option<String> {
    let line_start: usize =
        data.split_inclusive(|&b| b == b'\n').take(line.saturating_sub(1)).map(<[u8]>::len).sum();
    let is_number_byte =
        |b: u8| b.is_ascii_digit() || matches!(b, b'+' | b'-' | b'.' | b'e' | b'E');
    let end = (line_start + column).min(data.len());
    let mut start = end;
    while start > line_start && is_number_byte(data[start - 1]) {
        start -= 1;
    }
    let literal = std::str::from_utf8(&data[start..end]).ok()?;
    (!literal.is_empty()).then(|| literal.to_string())
}

pub(super) fn parse_json(
    data: &[u8],
    flavor: Flavor,
    limits: &SketchLimits,
) -> Result<(Sketch, SketchReport), SketchError> {
    let data = data.strip_prefix(b"\xef\xbb\xbf").unwrap_or(data);
    let reader = JsonReader {
        builder: RefCell::new(Builder::new(limits)),
        flavor: Cell::new(flavor),
        at: Cell::new(Where::Top),
        image: RefCell::new(None),
        failure: RefCell::new(None),
    };
    let mut de = serde_json::Deserializer::from_slice(data);
    RootSeed(&reader)
        .deserialize(&mut de)
        .and_then(|()| de.end())
        .map_err(|e| reader.error(e, data))?;
    // DifferSketching carries no image size; whatever `image` such a file has is not ours.
    let image = match reader.flavor.get() {
        Flavor::Differ => None,
        _ => reader.image.take().map(|v| json_image(&v)).transpose()?,
    };
    reader.builder.into_inner().finish(image)
}

fn json_image(value: &Value) -> Result<ImageSize, SketchError> {
    let field =
        |field: &str, reason: String| SketchError::JsonField { field: field.into(), reason };
    let obj = value.as_object().ok_or_else(|| {
        field("image", format!("{value} is not an object {{\"width\": W, \"height\": H}}"))
    })?;
    if let Some(key) = obj.keys().find(|k| !matches!(k.as_str(), "width" | "height")) {
        return Err(field(
            &format!("image.{key}"),
            "unknown field; expected `width` and `height`".into(),
        ));
    }
    let side = |name: &str| -> Result<u32, SketchError> {
        let path = format!("image.{name}");
        let v = obj.get(name).ok_or_else(|| field(&path, "missing".into()))?;
        v.as_u64()
            .filter(|&n| (1..=MAX_IMAGE_SIDE_PX as u64).contains(&n))
            .map(|n| n as u32)
            .ok_or_else(|| {
                field(
                    &path,
                    format!(
                        "{v} is not a whole number of pixels between 1 and {MAX_IMAGE_SIDE_PX}"
                    ),
                )
            })
    };
    Ok(ImageSize { width: side("width")?, height: side("height")? })
}

struct RootSeed<'r, 'l>(&'r JsonReader<'l>);

impl<'de> DeserializeSeed<'de> for RootSeed<'_, '_> {
    type Value = ();
    fn deserialize<D: Deserializer<'de>>(self, d: D) -> Result<(), D::Error> {
        d.deserialize_map(self)
    }
}

impl<'de> Visitor<'de> for RootSeed<'_, '_> {
    type Value = ();
    fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
        f.write_str("a sketch: an object with a `strokes` array")
    }
    fn visit_map<A: MapAccess<'de>>(self, mut map: A) -> Result<(), A::Error> {
        let r = self.0;
        let (mut strokes, mut image) = (false, false);
        while let Some(key) = map.next_key::<String>()? {
            match key.as_str() {
                "strokes" if strokes => return Err(de::Error::duplicate_field("strokes")),
                "strokes" => {
                    strokes = true;
                    r.at.set(Where::Strokes);
                    map.next_value_seed(StrokesSeed(r))?;
                }
                "image" if image => return Err(de::Error::duplicate_field("image")),
                "image" => {
                    image = true;
                    r.at.set(Where::Image);
                    *r.image.borrow_mut() = Some(map.next_value::<Value>()?);
                }
                _ => {
                    map.next_value::<IgnoredAny>()?;
                }
            }
            r.at.set(Where::Top);
        }
        if !strokes {
            return Err(r.fail(match r.flavor.get() {
                Flavor::Auto => r.not_a_sketch("the JSON object has no `strokes` array"),
                _ => SketchError::JsonField {
                    field: "strokes".into(),
                    reason: "missing: a sketch has a `strokes` array".into(),
                },
            }));
        }
        Ok(())
    }
}

struct StrokesSeed<'r, 'l>(&'r JsonReader<'l>);

impl<'de> DeserializeSeed<'de> for StrokesSeed<'_, '_> {
    type Value = ();
    fn deserialize<D: Deserializer<'de>>(self, d: D) -> Result<(), D::Error> {
        d.deserialize_seq(self)
    }
}

impl<'de> Visitor<'de> for StrokesSeed<'_, '_> {
    type Value = ();
    fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
        f.write_str("an array of strokes")
    }
    fn visit_seq<A: SeqAccess<'de>>(self, mut seq: A) -> Result<(), A::Error> {
        for i in 0.. {
            self.0.at.set(Where::Stroke(i));
            if seq.next_element_seed(StrokeSeed(self.0, i))?.is_none() {
                break;
            }
        }
        Ok(())
    }
}

struct StrokeSeed<'r, 'l>(&'r JsonReader<'l>, usize);

impl<'de> DeserializeSeed<'de> for StrokeSeed<'_, '_> {
    type Value = ();
    fn deserialize<D: Deserializer<'de>>(self, d: D) -> Result<(), D::Error> {
        d.deserialize_map(self)
    }
}

impl<'de> Visitor<'de> for StrokeSeed<'_, '_> {
    type Value = ();
    fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
        match self.0.flavor.get() {
            Flavor::Strokes => f.write_str("a stroke object with `points`"),
            Flavor::Differ => f.write_str("a stroke object with `path`"),
            Flavor::Auto => f.write_str("a stroke object with `points` or `path`"),
        }
    }
    fn visit_map<A: MapAccess<'de>>(self, mut map: A) -> Result<(), A::Error> {
        let (r, i) = (self.0, self.1);
        r.builder.borrow_mut().begin_stroke().map_err(|e| r.fail(e))?;
        let mut seen = false;
        while let Some(key) = map.next_key::<String>()? {
            let ours = match (key.as_str(), r.flavor.get()) {
                ("points", Flavor::Strokes) | ("path", Flavor::Differ) => true,
                ("points", Flavor::Auto) => {
                    r.flavor.set(Flavor::Strokes);
                    true
                }
                ("path", Flavor::Auto) => {
                    r.flavor.set(Flavor::Differ);
                    true
                }
                _ => false,
            };
            if !ours {
                map.next_value::<IgnoredAny>()?;
                continue;
            }
            if seen {
                return Err(de::Error::custom(format_args!("duplicate field `{key}`")));
            }
            seen = true;
            r.at.set(Where::Points(i));
            map.next_value_seed(PointsSeed(r, i))?;
            r.at.set(Where::Stroke(i));
        }
        if !seen {
            return Err(r.fail(match r.flavor.get() {
                Flavor::Auto => r.not_a_sketch(&format!(
                    "stroke {i} has neither `points` (stroke JSON) nor `path` (DifferSketching)"
                )),
                flavor => SketchError::JsonField {
                    field: format!("strokes[{i}]"),
                    reason: format!(
                        "has no `{}` array",
                        if flavor == Flavor::Differ { "path" } else { "points" }
                    ),
                },
            }));
        }
        r.builder.borrow_mut().end_stroke();
        Ok(())
    }
}

struct PointsSeed<'r, 'l>(&'r JsonReader<'l>, usize);

impl<'de> DeserializeSeed<'de> for PointsSeed<'_, '_> {
    type Value = ();
    fn deserialize<D: Deserializer<'de>>(self, d: D) -> Result<(), D::Error> {
        d.deserialize_seq(self)
    }
}

impl<'de> Visitor<'de> for PointsSeed<'_, '_> {
    type Value = ();
    fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
        f.write_str("an array of [x, y] points")
    }
    fn visit_seq<A: SeqAccess<'de>>(self, mut seq: A) -> Result<(), A::Error> {
        let (r, stroke) = (self.0, self.1);
        for point in 0.. {
            r.at.set(Where::Point(stroke, point));
            let Some(p) = seq.next_element_seed(PointSeed)? else { break };
            if !p.is_finite() {
                let value = format!("({}, {})", p.x, p.y);
                return Err(r.fail(SketchError::NonFinite { stroke, point, value }));
            }
            if let Some(&value) = p.to_array().iter().find(|v| !(v.abs() <= MAX_COORDINATE_PX)) {
                return Err(r.fail(SketchError::OutOfRange { stroke, point, value }));
            }
            r.builder.borrow_mut().push(p).map_err(|e| r.fail(e))?;
        }
        Ok(())
    }
}

struct PointSeed;

impl<'de> DeserializeSeed<'de> for PointSeed {
    type Value = DVec2;
    fn deserialize<D: Deserializer<'de>>(self, d: D) -> Result<DVec2, D::Error> {
        d.deserialize_seq(self)
    }
}

impl<'de> Visitor<'de> for PointSeed {
    type Value = DVec2;
    fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
        f.write_str("a point [x, y]")
    }
    fn visit_seq<A: SeqAccess<'de>>(self, mut seq: A) -> Result<DVec2, A::Error> {
        let x: f64 = seq.next_element()?.ok_or_else(|| de::Error::invalid_length(0, &self))?;
        let y: f64 = seq.next_element()?.ok_or_else(|| de::Error::invalid_length(1, &self))?;
        if seq.next_element::<IgnoredAny>()?.is_some() {
            return Err(de::Error::custom(
                "a point has more than two coordinates; expected [x, y]",
            ));
        }
        Ok(DVec2::new(x, y))
    }
}
