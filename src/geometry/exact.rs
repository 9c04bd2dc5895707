//! Exact arithmetic on `f64` inputs: floating-point expansions (Shewchuk), for the rare
//! calls a rounding-error filter cannot decide.
//!
//! An expansion is a sum of `f64` components, non-overlapping and ordered by increasing
//! magnitude, that represents a real number exactly; its sign is the sign of its largest
//! component. Sums and products of expansions are exact as long as no intermediate
//! product underflows or overflows (magnitudes between about 1e-290 and 1e290).

use glam::DVec3;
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

    /// `self + other`, exactly: Shewchuk's fast-expansion-sum with zero elimination (a
    /// merge by magnitude, `two_sum` at every step).
    pub fn add(&self, other: &Self) -> Self {
        let (e, f) = (&self.0, &other.0);
        if e.is_empty() {
            return other.clone();
        }
        if f.is_empty() {
            return self.clone();
        }
        let mut h = Vec::with_capacity(e.len() + f.len());
        let (mut i, mut j) = (0, 0);
        // The next component in order of increasing magnitude.
        let next = |i: &mut usize, j: &mut usize| -> f64 {
            if *j >= f.len() || (*i < e.len() && e[*i].abs() <= f[*j].abs()) {
                *i += 1;
                e[*i - 1]
            } else {
                *j += 1;
                f[*j - 1]
            }
        };
        let mut q = next(&mut i, &mut j);
        while i < e.len() || j < f.len() {
            let x = next(&mut i, &mut j);
            let (s, err) = two_sum(q, x);
            if err != 0.0 {
                h.push(err);
            }
            q = s;
        }
        if q != 0.0 || h.is_empty() {
            h.push(q);
        }
        if h.len() == 1 && h[0] == 0.0 {
            h.clear();
        }
        Self(h)
    }

    /// The same number in as few components as possible (Shewchuk's Compress): products
    /// and sums stay a handful of components long, however many operations made them.
    fn compress(self) -> Self {
        let e = self.0;
        let m = e.len();
        if m < 2 {
            return Self(e);
        }
        let mut g = vec![0.0; m];
        let mut bottom = m - 1;
        let mut q = e[m - 1];
        for i in (0..m - 1).rev() {
            let (big, small) = two_sum(q, e[i]);
            if small != 0.0 {
                g[bottom] = big;
                bottom -= 1;
                q = small;
            } else {
                q = big;
            }
        }
        g[bottom] = q;
        let mut h = Vec::with_capacity(m - bottom);
        for &gi in &g[bottom + 1..] {
            let (big, small) = two_sum(gi, q);
            if small != 0.0 {
                h.push(small);
            }
            q = big;
        }
        h.push(q);
        Self(h)
    }

    /// `-self`.
    pub fn neg(&self) -> Self {
        Self(self.0.iter().map(|x| -x).collect())
    }

    /// `self - other`, exactly.
    pub fn sub(&self, other: &Self) -> Self {
        self.add(&other.neg())
    }

    /// `self * b` for one `f64`, exactly (Shewchuk's scale-expansion with zero
    /// elimination).
    fn scale(&self, b: f64) -> Self {
        let e = &self.0;
        let mut h = Vec::with_capacity(2 * e.len());
        let Some(&first) = e.first() else {
            return Self::default();
        };
        let (mut q, err) = two_product(first, b);
        if err != 0.0 {
            h.push(err);
        }
        for &c in &e[1..] {
            let (p1, p0) = two_product(c, b);
            let (sum, err) = two_sum(q, p0);
            if err != 0.0 {
                h.push(err);
            }
            let (s, err) = two_sum(p1, sum);
            if err != 0.0 {
                h.push(err);
            }
            q = s;
        }
        if q != 0.0 {
            h.push(q);
        }
        Self(h)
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
            .compress()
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

/// True iff `d` lies exactly on the plane through `a`, `b`, `c` (exact `orient3d`; a
/// degenerate `a, b, c` spans no plane, and every point counts as on it).
pub fn on_plane(a: DVec3, b: DVec3, c: DVec3, d: DVec3) -> bool {
    let p = |v: DVec3| robust::Coord3D {
        x: v.x,
        y: v.y,
        z: v.z,
    };
    robust::orient3d(p(a), p(b), p(c), p(d)) == 0.0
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
        // Compression keeps long chains short and exact: (1 + 2^-30)^8 expanded is
        // sum binom(8, k) 2^(-30 k), every term an f64.
        let x = Expansion::from(1.0).add(&Expansion::from(2f64.powi(-30)));
        let mut p = Expansion::from(1.0);
        for _ in 0..8 {
            p = p.mul(&x);
        }
        assert!(p.0.len() <= 9, "{} components", p.0.len());
        let binom = [1.0, 8.0, 28.0, 56.0, 70.0, 56.0, 28.0, 8.0, 1.0];
        let want = binom
            .iter()
            .enumerate()
            .fold(Expansion::default(), |acc, (k, &b)| {
                acc.add(&Expansion::from(b * 2f64.powi(-30 * k as i32)))
            });
        assert_eq!(p.sub(&want).sign(), Ordering::Equal);
        assert_eq!(p.sub(&want.grow(1e-300)).sign(), Ordering::Less);
        assert_eq!(Expansion::diff(0.3, 0.1).approx(), 0.3 - 0.1);
    }
}
