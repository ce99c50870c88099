//! The inclusions of a unit cell: circles and ellipses.

use serde::Serialize;
use std::f64::consts::PI;

/// The shape of one inclusion.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub enum Shape {
    Circle {
        r: f64,
    },
    /// Semi-axes a >= b, major axis at `angle` radians from +x.
    Ellipse {
        a: f64,
        b: f64,
        angle: f64,
    },
}

impl Shape {
    pub fn area(&self) -> f64 {
        match *self {
            Shape::Circle { r } => PI * r * r,
            Shape::Ellipse { a, b, .. } => PI * a * b,
        }
    }
    /// The largest distance from the centre to the surface.
    pub fn extent(&self) -> f64 {
        match *self {
            Shape::Circle { r } => r,
            Shape::Ellipse { a, .. } => a,
        }
    }
    /// Point on the surface at parameter t in [0, 2 pi), relative to the centre.
    pub fn point(&self, t: f64) -> [f64; 2] {
        match *self {
            Shape::Circle { r } => [r * t.cos(), r * t.sin()],
            Shape::Ellipse { a, b, angle } => {
                let (x, y) = (a * t.cos(), b * t.sin());
                let (s, c) = angle.sin_cos();
                [c * x - s * y, s * x + c * y]
            }
        }
    }
}

/// One inclusion of the unit cell; its periodic images are implied.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Inclusion {
    pub centre: [f64; 2],
    pub shape: Shape,
}
