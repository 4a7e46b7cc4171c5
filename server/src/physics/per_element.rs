//! `PerElement`: a constant of the wall that is one number for the whole
//! mesh or one per element — Young's modulus, density, thickness and the
//! Lamé pair derived from them, when a scene reads them from the mesh
//! file's arrays. A uniform value is stored once, so a scene without
//! arrays costs what it cost before.

use crate::Real;

#[derive(Debug, Clone, PartialEq)]
pub enum PerElement<T> {
    /// The same value on every element.
    All(T),
    /// Element `e`'s value at index `e`.
    Each(Vec<T>),
}

impl<T: Copy> PerElement<T> {
    /// Element `e`'s value.
    #[inline]
    pub fn at(&self, e: usize) -> T {
        match self {
            PerElement::All(v) => *v,
            PerElement::Each(v) => v[e],
        }
    }

    /// The value applied to each element's value.
    pub fn map<U>(&self, f: impl Fn(T) -> U) -> PerElement<U> {
        match self {
            PerElement::All(v) => PerElement::All(f(*v)),
            PerElement::Each(v) => PerElement::Each(v.iter().map(|&x| f(x)).collect()),
        }
    }

    /// Two per-element values combined element by element (`n` elements).
    pub fn zip<U: Copy, W>(
        &self,
        other: &PerElement<U>,
        n: usize,
        f: impl Fn(T, U) -> W,
    ) -> PerElement<W> {
        match (self, other) {
            (PerElement::All(a), PerElement::All(b)) => PerElement::All(f(*a, *b)),
            _ => PerElement::Each((0..n).map(|e| f(self.at(e), other.at(e))).collect()),
        }
    }

    /// The uniform value, if there is one.
    pub fn uniform(&self) -> Option<T> {
        match self {
            PerElement::All(v) => Some(*v),
            PerElement::Each(_) => None,
        }
    }
}

impl PerElement<Real> {
    /// The smallest and largest element value (`n` elements).
    pub fn range(&self, n: usize) -> (Real, Real) {
        match self {
            PerElement::All(v) => (*v, *v),
            PerElement::Each(v) => v
                .iter()
                .take(n)
                .fold((Real::INFINITY, Real::NEG_INFINITY), |(lo, hi), &x| {
                    (lo.min(x), hi.max(x))
                }),
        }
    }
}

impl<T> From<T> for PerElement<T> {
    fn from(v: T) -> Self {
        PerElement::All(v)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn uniform_and_each_read_the_same_way() {
        let all = PerElement::All(2.0);
        let each = PerElement::Each(vec![1.0, 3.0]);
        assert_eq!(all.at(1), 2.0);
        assert_eq!(each.at(1), 3.0);
        assert_eq!(each.map(|x| 2.0 * x), PerElement::Each(vec![2.0, 6.0]));
        assert_eq!(
            all.zip(&each, 2, |a, b| a * b),
            PerElement::Each(vec![2.0, 6.0])
        );
        assert_eq!(all.zip(&all, 2, |a, b| a + b), PerElement::All(4.0));
        assert_eq!(each.range(2), (1.0, 3.0));
        assert_eq!(all.uniform(), Some(2.0));
        assert_eq!(each.uniform(), None);
    }
}
