//! What usvg would skip silently or multiply: malformed path data, point lists, lengths and
//! transforms are errors naming the element, and what `use` references and markers could
//! expand to is bounded by the limits before usvg builds anything.

use std::collections::{HashMap, HashSet};
use std::fmt;
use std::str::FromStr;

use usvg::roxmltree;

use super::{MAX_SVG_DEPTH, SVG_NS, XLINK_NS, element_error, shorten};
use crate::io::sketch::{SketchError, SketchLimits};

/// What one element or subtree would add to the drawing, for the limits.
#[derive(Debug, Clone, Copy, Default)]
pub(super) struct Cost {
    strokes: u64,
    vertices: u64,
}

impl std::ops::AddAssign for Cost {
    fn add_assign(&mut self, o: Cost) {
        self.strokes = self.strokes.saturating_add(o.strokes);
        self.vertices = self.vertices.saturating_add(o.vertices);
    }
}

fn svg_element<'a, 'i>(node: roxmltree::Node<'a, 'i>) -> Option<&'a str> {
    (node.is_element() && node.tag_name().namespace() == Some(SVG_NS))
        .then(|| node.tag_name().name())
}

/// Validates what usvg would otherwise skip silently (path data, point lists, shape lengths,
/// transforms) and returns each shape's own cost.
pub(super) fn validate_svg(
    doc: &roxmltree::Document,
) -> Result<HashMap<roxmltree::NodeId, Cost>, SketchError> {
    use svgtypes::PathSegment as S;
    let mut costs = HashMap::new();
    for node in doc.descendants() {
        let Some(tag) = svg_element(node) else { continue };
        let bad = |name: &str, value: &str, e: &dyn fmt::Display| {
            element_error(
                node,
                format!("attribute `{name}`=\"{}\" is malformed: {e}", shorten(value)),
            )
        };
        if let Some(t) = node.attribute("transform") {
            svgtypes::Transform::from_str(t).map_err(|e| bad("transform", t, &e))?;
        }
        let lengths = |names: &[&str]| -> Result<(), SketchError> {
            for &name in names {
                if let Some(v) = node.attribute(name)
                    && !(v.trim() == "auto" && matches!(name, "rx" | "ry"))
                {
                    svgtypes::Length::from_str(v.trim()).map_err(|e| bad(name, v, &e))?;
                }
            }
            Ok(())
        };
        let cost = match tag {
            "path" => {
                let d = node.attribute("d").unwrap_or("");
                let mut cost = Cost::default();
                for segment in svgtypes::PathParser::from(d) {
                    let segment = segment.map_err(|e| {
                        element_error(node, format!("path data `d` is malformed: {e}"))
                    })?;
                    let numbers: &[f64] = match &segment {
                        S::MoveTo { x, y, .. }
                        | S::LineTo { x, y, .. }
                        | S::SmoothQuadratic { x, y, .. } => &[*x, *y],
                        S::HorizontalLineTo { x, .. } => &[*x],
                        S::VerticalLineTo { y, .. } => &[*y],
                        S::CurveTo { x1, y1, x2, y2, x, y, .. } => &[*x1, *y1, *x2, *y2, *x, *y],
                        S::SmoothCurveTo { x2, y2, x, y, .. } => &[*x2, *y2, *x, *y],
                        S::Quadratic { x1, y1, x, y, .. } => &[*x1, *y1, *x, *y],
                        S::EllipticalArc { rx, ry, x, y, .. } => &[*rx, *ry, *x, *y],
                        S::ClosePath { .. } => &[],
                    };
                    // usvg stores f32: larger values would silently become infinite.
                    if let Some(v) = numbers.iter().find(|v| !(v.abs() <= f32::MAX as f64)) {
                        return Err(element_error(
                            node,
                            format!("path data `d` has the coordinate {v}, too large for SVG"),
                        ));
                    }
                    match segment {
                        S::MoveTo { .. } => cost.strokes += 1,
                        S::ClosePath { .. } => continue,
                        _ => {}
                    }
                    cost.vertices += 1;
                }
                cost
            }
            "polyline" | "polygon" => {
                let points = node.attribute("points").unwrap_or("");
                let mut n = 0u64;
                if !points.trim().is_empty() {
                    for number in svgtypes::NumberListParser::from(points.trim()) {
                        let v = number.map_err(|e| bad("points", points, &e))?;
                        if !(v.abs() <= f32::MAX as f64) {
                            return Err(bad(
                                "points",
                                points,
                                &format_args!("the coordinate {v} is too large for SVG"),
                            ));
                        }
                        n += 1;
                    }
                }
                if n % 2 == 1 {
                    return Err(bad(
                        "points",
                        points,
                        &format_args!("it has {n} numbers, not x y pairs"),
                    ));
                }
                Cost { strokes: 1, vertices: n / 2 + 1 }
            }
            "line" => {
                lengths(&["x1", "y1", "x2", "y2"])?;
                Cost { strokes: 1, vertices: 2 }
            }
            "rect" => {
                lengths(&["x", "y", "width", "height", "rx", "ry"])?;
                Cost { strokes: 1, vertices: 9 }
            }
            "circle" | "ellipse" => {
                lengths(&["cx", "cy", "r", "rx", "ry"])?;
                Cost { strokes: 1, vertices: 5 }
            }
            _ => continue,
        };
        costs.insert(node.id(), cost);
    }
    Ok(costs)
}

/// Elements whose content is never drawn where it stands (only referenced, or not geometry).
const NOT_DRAWN: [&str; 17] = [
    "defs",
    "symbol",
    "clipPath",
    "mask",
    "pattern",
    "marker",
    "linearGradient",
    "radialGradient",
    "filter",
    "style",
    "script",
    "metadata",
    "title",
    "desc",
    "image",
    "text",
    "foreignObject",
];

struct CostWalk<'a, 'i> {
    own: HashMap<roxmltree::NodeId, Cost>,
    ids: HashMap<&'a str, roxmltree::Node<'a, 'i>>,
    memo: HashMap<roxmltree::NodeId, Cost>,
    active: HashSet<roxmltree::NodeId>,
}

impl<'a, 'i> CostWalk<'a, 'i> {
    /// What `node` draws where it stands, `use` references expanded as usvg does.
    fn drawn(&mut self, node: roxmltree::Node<'a, 'i>, depth: usize) -> Result<Cost, SketchError> {
        let Some(tag) = svg_element(node) else { return Ok(Cost::default()) };
        if depth > MAX_SVG_DEPTH {
            return Err(element_error(
                node,
                format!("elements (and `use` references) nest deeper than {MAX_SVG_DEPTH} levels"),
            ));
        }
        if let Some(&cost) = self.own.get(&node.id()) {
            return Ok(cost);
        }
        match tag {
            "use" => {
                let href = node.attribute((XLINK_NS, "href")).or_else(|| node.attribute("href"));
                let Some(target) =
                    href.and_then(|h| h.strip_prefix('#')).and_then(|id| self.ids.get(id).copied())
                else {
                    return Ok(Cost::default());
                };
                // A cycle is an error in SVG; usvg skips direct ones and fails on the others
                // with a message that does not say why.
                if self.active.contains(&target.id()) || node.ancestors().any(|a| a == target) {
                    let id = shorten(target.attribute("id").unwrap_or_default());
                    return Err(element_error(
                        node,
                        format!("refers to `#{id}`, which contains this reference (a cycle)"),
                    ));
                }
                if let Some(&cost) = self.memo.get(&target.id()) {
                    return Ok(cost);
                }
                self.active.insert(target.id());
                let cost = self.content(target, depth + 1);
                self.active.remove(&target.id());
                let cost = cost?;
                self.memo.insert(target.id(), cost);
                Ok(cost)
            }
            t if NOT_DRAWN.contains(&t) => Ok(Cost::default()),
            _ => self.children(node, depth),
        }
    }

    /// What `node` draws when referenced (a `symbol`'s or `marker`'s content, too).
    fn content(
        &mut self,
        node: roxmltree::Node<'a, 'i>,
        depth: usize,
    ) -> Result<Cost, SketchError> {
        match svg_element(node) {
            Some(t) if NOT_DRAWN.contains(&t) => self.children(node, depth),
            _ => self.drawn(node, depth),
        }
    }

    fn children(
        &mut self,
        node: roxmltree::Node<'a, 'i>,
        depth: usize,
    ) -> Result<Cost, SketchError> {
        let mut cost = Cost::default();
        for child in node.children() {
            cost += self.drawn(child, depth + 1)?;
        }
        Ok(cost)
    }
}

/// Bounds what the drawing can become before usvg builds it: `use` references and markers
/// copy content, so a small file can expand exponentially (usvg stops only at 1 M elements,
/// and each copy of a long path is the whole path again).
pub(super) fn check_svg_cost(
    doc: &roxmltree::Document,
    own: HashMap<roxmltree::NodeId, Cost>,
    limits: &SketchLimits,
) -> Result<(), SketchError> {
    let mut ids = HashMap::new();
    for node in doc.descendants() {
        if let Some(id) = node.attribute("id") {
            ids.entry(id).or_insert(node);
        }
    }
    let mut walk = CostWalk { own, ids, memo: HashMap::new(), active: HashSet::new() };
    let mut total = walk.drawn(doc.root_element(), 0)?;
    // A marker is drawn at vertices of the paths that use it; assume all of them do.
    let mut marker = Cost::default();
    for node in doc.descendants().filter(|n| svg_element(*n) == Some("marker")) {
        marker += walk.content(node, 0)?;
    }
    if marker.strokes > 0 {
        total.strokes = total.strokes.saturating_add(total.vertices.saturating_mul(marker.strokes));
        total.vertices =
            total.vertices.saturating_add(total.vertices.saturating_mul(marker.vertices));
    }
    if total.strokes > limits.max_strokes as u64 {
        return Err(SketchError::TooManyStrokes { limit: limits.max_strokes });
    }
    if total.vertices > limits.max_points as u64 {
        return Err(SketchError::TooManyPoints { limit: limits.max_points });
    }
    Ok(())
}
