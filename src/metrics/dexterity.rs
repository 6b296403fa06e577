//! Dexterity: `sigma_min(G)`, the smallest of the six singular values of the grasp matrix.

use super::grasp_matrix::{gram_eigen, gram_matrix, smallest_eigenpair};
use super::Contact;

/// Relative rank tolerance: an eigenvalue of `G G^T` at or below `RANK_RTOL * lambda_max`
/// is round-off of a true zero, so `G` is taken to have rank < 6 and `sigma_min` is 0.
pub const RANK_RTOL: f64 = 1e-12;

/// `sigma_min` from the smallest and largest eigenvalues of `G G^T`: `sqrt(lambda_min)`,
/// or exactly 0 when `lambda_min` is at most `RANK_RTOL * lambda_max` (rank-deficient `G`,
/// including negative round-off).
pub fn sigma_min_from_eigenvalues(lambda_min: f64, lambda_max: f64) -> f64 {
    if lambda_min <= RANK_RTOL * lambda_max.max(0.0) {
        0.0
    } else {
        lambda_min.sqrt()
    }
}

/// `sigma_min(G)` via the 6x6 `G G^T`, so that rank < 6 (e.g. fewer than two contacts)
/// yields 0, which an SVD of a 6 x 3 `G` would miss. Empty contacts give 0.
pub fn sigma_min(contacts: &[Contact]) -> f64 {
    if contacts.is_empty() {
        return 0.0;
    }
    let eigen = gram_eigen(&gram_matrix(contacts));
    let (lambda_min, _) = smallest_eigenpair(&eigen);
    sigma_min_from_eigenvalues(lambda_min, eigen.eigenvalues.max())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::metrics::grasp_matrix::{grasp_matrix, tests::lcg_contacts};
    use glam::DVec3;

    fn six_face_cube() -> Vec<Contact> {
        let mut v = Vec::new();
        for axis in [DVec3::X, DVec3::Y, DVec3::Z] {
            v.push(Contact::new(axis * 0.5, -axis));
            v.push(Contact::new(-axis * 0.5, axis));
        }
        v
    }

    #[test]
    fn single_contact_has_zero_sigma_min() {
        for p in [DVec3::ZERO, DVec3::new(0.5, 0.0, 0.0), DVec3::new(0.3, -0.2, 0.7)] {
            let s = sigma_min(&[Contact::new(p, -DVec3::X)]);
            assert_eq!(s, 0.0, "single contact at {p}: sigma_min {s}");
        }
    }

    #[test]
    fn two_opposing_contacts_have_zero_sigma_min() {
        // Torque block = 2 * 0.25 * (I - e_x e_x^T): zero eigenvalue for torque about x.
        let contacts = [
            Contact::new(DVec3::new(0.5, 0.0, 0.0), -DVec3::X),
            Contact::new(DVec3::new(-0.5, 0.0, 0.0), DVec3::X),
        ];
        assert_eq!(sigma_min(&contacts), 0.0, "two opposing: sigma_min");
    }

    #[test]
    fn six_face_cube_has_sigma_min_one() {
        // Force block: sum I = 6 I. Off-diagonal: sum [p_i]x = [sum p_i]x = 0.
        // Torque block: sum [p]x [p]x^T = sum (|p|^2 I - p p^T); each axis pair gives
        // 2 * 0.25 * (I - e e^T), summed over x, y, z: 0.5 * (3I - I) = I.
        // So G G^T = diag(6,6,6,1,1,1) and sigma_min = sqrt(1) = 1.
        let contacts = six_face_cube();
        let gram = gram_matrix(&contacts);
        for r in 0..6 {
            for c in 0..6 {
                let expected = match (r == c, r < 3) {
                    (true, true) => 6.0,
                    (true, false) => 1.0,
                    _ => 0.0,
                };
                assert!(
                    (gram[(r, c)] - expected).abs() < 1e-12,
                    "six-face cube: G G^T ({r},{c}) = {}",
                    gram[(r, c)]
                );
            }
        }
        let s = sigma_min(&contacts);
        assert!((s - 1.0).abs() < 1e-12, "six-face cube: sigma_min {s}, expected 1");
    }

    #[test]
    fn sigma_min_matches_svd_of_full_grasp_matrix() {
        // Independent check with nalgebra's SVD of the 6 x 3N matrix (3N >= 6, so all six
        // singular values are returned). N >= 3: two contacts always leave a null wrench.
        for (n, seed) in [(3, 5), (4, 8), (7, 13), (12, 21)] {
            let contacts = lcg_contacts(n, seed);
            let svd = grasp_matrix(&contacts).svd(false, false);
            let expected = svd.singular_values.min();
            let s = sigma_min(&contacts);
            assert!(
                (s - expected).abs() < 1e-9,
                "random n={n} seed={seed}: eigen {s} vs svd {expected}"
            );
            assert!(s > 1e-3, "random n={n} seed={seed}: expected full rank, got {s}");
        }
        let svd = grasp_matrix(&six_face_cube()).svd(false, false);
        assert!((svd.singular_values.min() - 1.0).abs() < 1e-12, "six-face cube: svd");
    }

    #[test]
    fn rank_tolerance_zeroes_round_off_only() {
        assert_eq!(sigma_min_from_eigenvalues(-1e-17, 6.0), 0.0, "negative round-off");
        assert_eq!(sigma_min_from_eigenvalues(1e-15, 6.0), 0.0, "positive round-off");
        assert_eq!(sigma_min_from_eigenvalues(0.25, 6.0), 0.5, "genuine eigenvalue");
    }
}
