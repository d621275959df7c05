//! Compensated summation, for checks over millions of values whose
//! tolerance must follow from the arithmetic rather than from the grid's
//! size.
//!
//! A plain left-to-right sum of `n` positive values has a relative error
//! of up to `(n − 1)·ε` (ε = [`f64::EPSILON`]): for 2²⁶ voxels that is
//! 7·10⁻⁹, so a check at 10⁻⁹ fails on the largest grid accepted however
//! right the masses are. Neumaier's variant of Kahan summation carries the
//! rounding error of each addition in a second accumulator; for values
//! of one sign its result is within `2ε` of the exact sum for any `n` up
//! to about `1/ε` terms.

/// The sum of `values`, compensated (Neumaier).
pub fn compensated<I: IntoIterator<Item = f64>>(values: I) -> f64 {
    let (mut sum, mut carry) = (0.0f64, 0.0f64);
    for x in values {
        let t = sum + x;
        if sum.abs() >= x.abs() {
            carry += (sum - t) + x;
        } else {
            carry += (x - t) + sum;
        }
        sum = t;
    }
    sum + carry
}

/// Relative error bound of [`compensated`] over values of one sign.
pub const COMPENSATED_REL_ERROR: f64 = 2.0 * f64::EPSILON;

#[cfg(test)]
mod tests {
    use super::*;

    /// The largest grid accepted (2²⁶ voxels) summed voxel by voxel: the
    /// plain sum is off by more than the old 1e-9 tolerance, the
    /// compensated one is within its bound.
    #[test]
    fn two_to_the_26_voxel_masses_sum_within_the_bound() {
        let n = 1usize << 26; // the largest grid accepted: volume::MAX_VOXELS
        let m = 1000.0 * 1e-9; // 1 mm³ of water, kg
        let exact = n as f64 * m;
        let plain: f64 = (0..n).map(|_| m).sum();
        let good = compensated((0..n).map(|_| m));
        assert!(((plain - exact) / exact).abs() > 1e-9, "{plain} vs {exact}");
        assert!(((good - exact) / exact).abs() <= COMPENSATED_REL_ERROR);
    }

    #[test]
    fn mixed_magnitudes_keep_the_small_ones() {
        let v = [1.0, 1e100, 1.0, -1e100];
        assert_eq!(compensated(v), 2.0);
    }
}
