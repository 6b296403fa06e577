//! A small XML element tree, written with two-space indents and escaped attribute values,
//! and the number formats MJCF attributes use.

use crate::math::{Pose, Quat, Vec3};
use std::fmt::Write;

/// One XML element: a tag, its attributes in order, and its children.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Element {
    pub tag: String,
    pub attributes: Vec<(String, String)>,
    pub children: Vec<Element>,
}

impl Element {
    /// An element with no attributes or children.
    pub fn new(tag: &str) -> Self {
        Self {
            tag: tag.to_string(),
            ..Self::default()
        }
    }

    /// Adds an attribute.
    pub fn attr(mut self, name: &str, value: impl ToString) -> Self {
        self.attributes.push((name.to_string(), value.to_string()));
        self
    }

    /// Adds `pos` and `quat` attributes for `pose` (MuJoCo's quaternion order is w x y z).
    pub fn pose(self, pose: &Pose) -> Self {
        self.attr("pos", vec3(pose.translation))
            .attr("quat", quat(pose.rotation))
    }

    /// Adds a child.
    pub fn child(mut self, child: Element) -> Self {
        self.children.push(child);
        self
    }

    /// Adds children.
    pub fn children(mut self, children: impl IntoIterator<Item = Element>) -> Self {
        self.children.extend(children);
        self
    }

    /// The element and its children as text, with an XML declaration.
    pub fn to_document(&self) -> String {
        let mut out = String::from("<?xml version=\"1.0\" encoding=\"utf-8\"?>\n");
        self.write(&mut out, 0);
        out
    }

    fn write(&self, out: &mut String, depth: usize) {
        let indent = "  ".repeat(depth);
        let _ = write!(out, "{indent}<{}", self.tag);
        for (name, value) in &self.attributes {
            let _ = write!(out, " {name}=\"{}\"", quick_xml::escape::escape(value.as_str()));
        }
        if self.children.is_empty() {
            out.push_str("/>\n");
            return;
        }
        out.push_str(">\n");
        for c in &self.children {
            c.write(out, depth + 1);
        }
        let _ = writeln!(out, "{indent}</{}>", self.tag);
    }
}

/// Numbers separated by spaces, each in the shortest form that reads back exactly.
pub fn numbers(values: impl IntoIterator<Item = f32>) -> String {
    let mut out = String::new();
    for (i, v) in values.into_iter().enumerate() {
        if i > 0 {
            out.push(' ');
        }
        let _ = write!(out, "{v}");
    }
    out
}

/// `x y z`.
pub fn vec3(v: Vec3) -> String {
    numbers(v.to_array())
}

/// `w x y z`, MuJoCo's order.
pub fn quat(q: Quat) -> String {
    numbers([q.w, q.x, q.y, q.z])
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn attributes_are_escaped_and_empty_elements_closed() {
        let doc = Element::new("a")
            .attr("name", "x<\"&'>y")
            .child(Element::new("b").attr("v", numbers([1.0, -0.5, 1e-7])))
            .to_document();
        assert!(doc.contains("name=\"x&lt;&quot;&amp;&apos;&gt;y\""), "{doc}");
        assert!(doc.contains("  <b v=\"1 -0.5 0.0000001\"/>\n"), "{doc}");
        assert!(doc.ends_with("</a>\n"), "{doc}");
    }

    #[test]
    fn quaternions_are_written_w_first() {
        assert_eq!(quat(Quat::IDENTITY), "1 0 0 0");
    }
}
