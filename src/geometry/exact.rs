//! Exact arithmetic on `f64` inputs: floating-point expansions (Shewchuk), for the rare
//! calls a rounding-error filter cannot decide.
//!
//! An expansion is a sum of `f64` components, non-overlapping and ordered by increasing
//! magnitude, that represents a real number exactly; its sign is the sign of its largest
//! component. Sums and products of expansions are exact as long as no intermediate
//! product underflows or overflows (magnitudes between about 1e-290 and 1e290).

use std::cmp::Ordering;

/// `a + b` as `(sum, error)` exactly (Knuth's two-sum).
#[inline]
pub fn two_sum(a: f64, b: f64) -> (f64, f64) {
    let s = a + b;
    let bv = s - a;
    let av = s - bv;
    (s, (a - av) + (b - bv))
}

/// `a * b` as `(product, error)` exactly (fused multiply-add).
#[inline]
pub fn two_product(a: f64, b: f64) -> (f64, f64) {
    let p = a * b;
    (p, a.mul_add(b, -p))
}

/// An exact real number: the sum of its components.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Expansion(Vec<f64>);

impl Expansion {
    /// The number `x`.
    pub fn from(x: f64) -> Self {
        Self(if x == 0.0 { Vec::new() } else { vec![x] })
    }

    /// `a - b`, exactly.
    pub fn diff(a: f64, b: f64) -> Self {
        let (s, e) = two_sum(a, -b);
        Self([e, s].into_iter().filter(|&x| x != 0.0).collect())
    }

    /// The sign of the number.
    pub fn sign(&self) -> Ordering {
        match self.0.last() {
            None => Ordering::Equal,
            Some(&x) => x.partial_cmp(&0.0).unwrap_or(Ordering::Equal),
        }
    }

    /// `self + x`, exactly (grow-expansion with zero elimination).
    fn grow(&self, x: f64) -> Self {
        let mut q = x;
        let mut out = Vec::with_capacity(self.0.len() + 1);
        for &c in &self.0 {
            let (s, e) = two_sum(q, c);
            if e != 0.0 {
                out.push(e);
            }
            q = s;
        }
        if q != 0.0 {
            out.push(q);
        }
        Self(out)
    }

    /// `self + other`, exactly.
    pub fn add(&self, other: &Self) -> Self {
        let (big, small) = if self.0.len() >= other.0.len() {
            (self, other)
        } else {
            (other, self)
        };
        small.0.iter().fold(big.clone(), |acc, &x| acc.grow(x))
    }

    /// `-self`.
    pub fn neg(&self) -> Self {
        Self(self.0.iter().map(|x| -x).collect())
    }

    /// `self - other`, exactly.
    pub fn sub(&self, other: &Self) -> Self {
        self.add(&other.neg())
    }

    /// `self * b` for one `f64`, exactly (scale-expansion).
    fn scale(&self, b: f64) -> Self {
        let mut acc = Self::default();
        for &c in &self.0 {
            let (p, e) = two_product(c, b);
            acc = acc.grow(e).grow(p);
        }
        acc
    }

    /// `self * other`, exactly.
    pub fn mul(&self, other: &Self) -> Self {
        let (long, short) = if self.0.len() >= other.0.len() {
            (self, other)
        } else {
            (other, self)
        };
        short
            .0
            .iter()
            .fold(Self::default(), |acc, &b| acc.add(&long.scale(b)))
    }

    /// A nearby `f64` (the sum of the components, rounded).
    pub fn approx(&self) -> f64 {
        self.0.iter().sum()
    }
}

/// The exact sign of `terms[0] + terms[1] + ...`.
pub fn sum_sign(terms: &[f64]) -> Ordering {
    terms
        .iter()
        .fold(Expansion::default(), |acc, &t| acc.grow(t))
        .sign()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sums_and_products_are_exact() {
        // 0.1 + 0.2 - 0.3 is not zero in f64 inputs: exactly 2^-54 + ... > 0.
        assert_eq!(sum_sign(&[0.1, 0.2, -0.3]), Ordering::Greater);
        assert_eq!(sum_sign(&[1e300, 1.0, -1e300, -1.0]), Ordering::Equal);
        assert_eq!(sum_sign(&[1e300, 1e-300, -1e300]), Ordering::Greater);
        // (1 + 2^-52)^2 - 1 - 2^-51 = 2^-104 exactly.
        let x = Expansion::from(1.0 + f64::EPSILON);
        let sq = x.mul(&x);
        let rest = sq
            .sub(&Expansion::from(1.0))
            .sub(&Expansion::from(2.0 * f64::EPSILON));
        assert_eq!(rest.approx(), f64::EPSILON * f64::EPSILON);
        assert_eq!(Expansion::diff(0.3, 0.3).sign(), Ordering::Equal);
        assert_eq!(Expansion::diff(0.3, 0.1).approx(), 0.3 - 0.1);
    }
}
