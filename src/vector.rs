//! Small vectors of D = 2 or 3 components as arrays, with sums taken from the first axis
//! (the order every pair loop uses, so that 2D results do not depend on the dimension the
//! code was written for). A plane vector's length is `hypot`, as it always was.

/// a . b
#[inline(always)]
pub fn dot<const D: usize>(a: [f64; D], b: [f64; D]) -> f64 {
    let mut s = a[0] * b[0];
    for k in 1..D {
        s += a[k] * b[k];
    }
    s
}

/// |a|^2
#[inline(always)]
pub fn norm2<const D: usize>(a: [f64; D]) -> f64 {
    dot(a, a)
}

/// |a| (`hypot` in the plane).
#[inline(always)]
pub fn norm<const D: usize>(a: [f64; D]) -> f64 {
    if D == 2 {
        a[0].hypot(a[1])
    } else {
        norm2(a).sqrt()
    }
}

/// a - b
#[inline(always)]
pub fn sub<const D: usize>(a: [f64; D], b: [f64; D]) -> [f64; D] {
    std::array::from_fn(|k| a[k] - b[k])
}

/// a + b
#[inline(always)]
pub fn add<const D: usize>(a: [f64; D], b: [f64; D]) -> [f64; D] {
    std::array::from_fn(|k| a[k] + b[k])
}

/// s a
#[inline(always)]
pub fn scale<const D: usize>(s: f64, a: [f64; D]) -> [f64; D] {
    std::array::from_fn(|k| s * a[k])
}
