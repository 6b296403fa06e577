//! Torque optimisation: the major axis of the force ellipsoid, the eigenvector of `G G^T` for
//! its largest eigenvalue (the direction in which the grasp can exert the most wrench, the
//! paper's stated purpose and its Figs. 14-15; the published code's smallest eigenvalue of
//! `(G G^T)^-1` is the same vector), and the score `t` from its force part. The minor axis
//! (smallest eigenvalue, which one sentence of the paper names) is kept as its own columns.

use super::grasp_matrix::{gram_eigen, gram_matrix, largest_eigenpair, smallest_eigenpair};
use super::Contact;

/// Components whose absolute value is within this of the largest count as tied in
/// [`fix_sign`], so round-off cannot flip the choice between equal components.
pub const SIGN_TIE_TOL: f64 = 1e-9;

/// Below this force-part norm `v_z / ||v_xyz||` is undefined and the neutral values apply.
const FORCE_PART_MIN_NORM: f64 = 1e-12;

/// Fixes an eigenvector's arbitrary sign deterministically: negate `v` if its component of
/// largest absolute value is negative. Ties (components within [`SIGN_TIE_TOL`] of the
/// largest) go to the lowest index. The zero vector is returned unchanged.
pub fn fix_sign(v: [f64; 6]) -> [f64; 6] {
    let largest = v.iter().fold(0.0_f64, |m, x| m.max(x.abs()));
    let k = v.iter().position(|x| x.abs() >= largest - SIGN_TIE_TOL).unwrap_or(0);
    if v[k] < 0.0 {
        v.map(|x| -x)
    } else {
        v
    }
}

/// Which axis of the force ellipsoid the torque score reads.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum EllipsoidAxis {
    /// Largest eigenvalue of `G G^T`: the best-resisted wrench (default).
    Major,
    /// Smallest eigenvalue: the least-resisted wrench.
    Minor,
}

/// The unit eigenvector of `G G^T` for the chosen axis, sign fixed by [`fix_sign`]. Empty
/// contacts give the zero vector.
pub fn torque_eigenvector(contacts: &[Contact], axis: EllipsoidAxis) -> [f64; 6] {
    if contacts.is_empty() {
        return [0.0; 6];
    }
    let eigen = gram_eigen(&gram_matrix(contacts));
    let (_, v) = match axis {
        EllipsoidAxis::Major => largest_eigenpair(&eigen),
        EllipsoidAxis::Minor => smallest_eigenpair(&eigen),
    };
    fix_sign(v)
}

/// The norm of the force part `v[0..3]`.
fn force_norm(v: &[f64; 6]) -> f64 {
    (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt()
}

/// Torque score `t = 0.5 + 0.5 * v_z / ||v_xyz||` in `[0, 1]` (depends on `v`'s sign, so
/// pass a [`fix_sign`]ed vector). When `||v_xyz|| < 1e-12` the direction has no force part
/// and `t` is defined as the neutral 0.5.
pub fn torque_t(v: &[f64; 6]) -> f64 {
    let norm = force_norm(v);
    if norm < FORCE_PART_MIN_NORM {
        0.5
    } else {
        0.5 + 0.5 * (v[2] / norm).clamp(-1.0, 1.0)
    }
}

/// Sign-independent torque score `|v_z| / ||v_xyz||` in `[0, 1]`; defined as 0 when
/// `||v_xyz|| < 1e-12` (no force part, so no vertical component either).
pub fn torque_t_sign_free(v: &[f64; 6]) -> f64 {
    let norm = force_norm(v);
    if norm < FORCE_PART_MIN_NORM {
        0.0
    } else {
        (v[2].abs() / norm).min(1.0)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::metrics::grasp_matrix::{grasp_matrix, tests::lcg_contacts};
    use glam::DVec3;
    use nalgebra::Vector6;

    #[test]
    fn major_axis_is_the_unit_eigenvector_of_the_largest_singular_value() {
        for (n, seed) in [(1, 1), (2, 17), (3, 5), (5, 31), (10, 77)] {
            let contacts = lcg_contacts(n, seed);
            let gram = gram_matrix(&contacts);
            let v = Vector6::from_column_slice(&torque_eigenvector(&contacts, EllipsoidAxis::Major));
            let lambda = v.dot(&(gram * v));
            // Independent: sigma_max(G)^2 from an SVD of G itself.
            let expected = grasp_matrix(&contacts).svd(false, false).singular_values.max().powi(2);
            assert!(
                (lambda - expected).abs() < 1e-9 * expected,
                "n={n} seed={seed}: {lambda} vs {expected}"
            );
            assert!(
                (gram * v - v * lambda).norm() < 1e-9 * expected,
                "n={n} seed={seed}: residual"
            );
        }
    }

    #[test]
    fn contacts_spread_in_a_horizontal_plane_resist_horizontal_forces_best() {
        // Four contacts at height 0.05 spread along x: the coupling term [sum p]x boosts
        // forces across sum p = (0,0,4h), and the torque stiffness about y (sum |p|^2 - p_y^2)
        // beats the one about x, so the major axis pushes along x: no vertical force part.
        let h = 0.05;
        let contacts: Vec<Contact> = [-0.08, -0.03, 0.03, 0.08]
            .iter()
            .map(|&x| Contact::new(DVec3::new(x, 0.0, h), -DVec3::Z))
            .collect();
        let v = torque_eigenvector(&contacts, EllipsoidAxis::Major);
        let force = DVec3::new(v[0], v[1], v[2]);
        assert!(
            force.x.abs() / force.length() > 0.999,
            "major force part {force:?} should lie along x"
        );
        assert!(torque_t_sign_free(&v) < 1e-9, "sign-free t {}", torque_t_sign_free(&v));
        assert!((torque_t(&v) - 0.5).abs() < 1e-9, "t {}", torque_t(&v));
    }

    #[test]
    fn contacts_spread_vertically_resist_vertical_forces_best() {
        // Contacts in the plane y = 0.05 spread along z: the pair (force z, torque x) has the
        // stiffer torque (h^2 + z^2 against h^2), so the major axis is a vertical force.
        let contacts: Vec<Contact> = [-0.08, -0.03, 0.03, 0.08]
            .iter()
            .map(|&z| Contact::new(DVec3::new(0.0, 0.05, z), -DVec3::Y))
            .collect();
        let v = torque_eigenvector(&contacts, EllipsoidAxis::Major);
        assert!(
            torque_t_sign_free(&v) > 0.999,
            "sign-free t {} for v {v:?}",
            torque_t_sign_free(&v)
        );
        // The minor axis of a hand-sized grasp is almost a pure torque (force block N I
        // against a torque block of order N |p|^2).
        let minor = torque_eigenvector(&contacts, EllipsoidAxis::Minor);
        let force_norm = (minor[0].powi(2) + minor[1].powi(2) + minor[2].powi(2)).sqrt();
        assert!(force_norm < 0.1, "minor axis force part {force_norm}");
    }

    #[test]
    fn minor_axis_is_unit_smallest_eigenvector_for_random_contacts() {
        for (n, seed) in [(1, 1), (2, 17), (3, 5), (5, 31), (10, 77)] {
            let contacts = lcg_contacts(n, seed);
            let gram = gram_matrix(&contacts);
            let v = torque_eigenvector(&contacts, EllipsoidAxis::Minor);
            let vv = Vector6::from_column_slice(&v);
            assert!((vv.norm() - 1.0).abs() < 1e-12, "n={n} seed={seed}: not unit");
            let lambda = vv.dot(&(gram * vv));
            // Independent smallest eigenvalue: square of the smallest singular value of G
            // (0 when 3N < 6, where the SVD returns fewer than six values).
            let svd = grasp_matrix(&contacts).svd(false, false);
            let expected = if 3 * n >= 6 {
                svd.singular_values.min().powi(2)
            } else {
                0.0
            };
            assert!(
                (lambda - expected).abs() < 1e-9,
                "n={n} seed={seed}: lambda {lambda} vs smallest {expected}"
            );
            let residual = (gram * vv - vv * lambda).norm();
            assert!(residual < 1e-9, "n={n} seed={seed}: eigen residual {residual}");
            let k = (0..6)
                .max_by(|&a, &b| v[a].abs().total_cmp(&v[b].abs()).then(b.cmp(&a)))
                .unwrap();
            assert!(v[k] > 0.0, "n={n} seed={seed}: largest component {k} negative");
            let t = torque_t(&v);
            let tf = torque_t_sign_free(&v);
            assert!((0.0..=1.0).contains(&t), "n={n} seed={seed}: t {t}");
            assert!((0.0..=1.0).contains(&tf), "n={n} seed={seed}: sign-free {tf}");
        }
    }

    #[test]
    fn two_contact_null_space_gives_minor_t_one() {
        // G^T w = 0 requires f = p_i x tau for both contacts, so tau || p1 - p2.
        // p1 = (1,0,0), p2 = (0,1,0): tau = (1,-1,0), f = p1 x tau = (0,0,-1), so the
        // only null direction is (0,0,-1,1,-1,0)/sqrt(3). Its three equal-magnitude
        // components tie; the lowest index (2) is made positive: (0,0,1,-1,1,0)/sqrt(3),
        // giving t = 0.5 + 0.5 * 1 = 1 and sign-free 1.
        let contacts = [Contact::new(DVec3::X, -DVec3::X), Contact::new(DVec3::Y, -DVec3::Y)];
        let v = torque_eigenvector(&contacts, EllipsoidAxis::Minor);
        let r = 1.0 / 3f64.sqrt();
        let expected = [0.0, 0.0, r, -r, r, 0.0];
        for i in 0..6 {
            assert!(
                (v[i] - expected[i]).abs() < 1e-9,
                "two contacts: v[{i}] = {}, expected {}",
                v[i],
                expected[i]
            );
        }
        assert!((torque_t(&v) - 1.0).abs() < 1e-9, "two contacts: t");
        assert!((torque_t_sign_free(&v) - 1.0).abs() < 1e-9, "two contacts: sign-free");
    }

    #[test]
    fn pure_torque_eigenvector_gives_neutral_scores() {
        // Two opposing x contacts: G G^T = diag(2,2,2,0,0.5,0.5); the smallest eigenvector
        // is the pure torque e_3, whose force part is zero: t = 0.5, sign-free 0.
        let contacts = [
            Contact::new(DVec3::new(0.5, 0.0, 0.0), -DVec3::X),
            Contact::new(DVec3::new(-0.5, 0.0, 0.0), DVec3::X),
        ];
        let v = torque_eigenvector(&contacts, EllipsoidAxis::Minor);
        assert!((v[3] - 1.0).abs() < 1e-12, "two opposing: v = {v:?}, expected e_3");
        assert_eq!(torque_t(&v), 0.5, "two opposing: t");
        assert_eq!(torque_t_sign_free(&v), 0.0, "two opposing: sign-free");
    }

    #[test]
    fn sign_rule_flips_on_largest_component_and_breaks_ties_low() {
        let flipped = fix_sign([0.1, -0.9, 0.2, 0.0, 0.0, 0.3]);
        assert_eq!(flipped, [-0.1, 0.9, -0.2, -0.0, -0.0, -0.3], "largest negative: flip");
        let kept = fix_sign([0.1, 0.9, -0.2, 0.0, 0.0, -0.3]);
        assert_eq!(kept, [0.1, 0.9, -0.2, 0.0, 0.0, -0.3], "largest positive: keep");
        let tie = fix_sign([0.0, -0.5, 0.5, 0.5, 0.0, -0.5]);
        assert_eq!(tie, [-0.0, 0.5, -0.5, -0.5, -0.0, 0.5], "tie: lowest index wins");
        assert_eq!(fix_sign([0.0; 6]), [0.0; 6], "zero vector unchanged");
    }

    #[test]
    fn t_follows_vertical_force_fraction() {
        // Force part (0, 0.6, -0.8): v_z / ||v_xyz|| = -0.8, so t = 0.1, sign-free 0.8.
        let v = [0.0, 0.6, -0.8, 0.0, 0.0, 0.0];
        assert!((torque_t(&v) - 0.1).abs() < 1e-12, "downward: t");
        assert!((torque_t_sign_free(&v) - 0.8).abs() < 1e-12, "downward: sign-free");
    }
}
