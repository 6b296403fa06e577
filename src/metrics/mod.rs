//! Grasp-quality metrics: force closure, dexterity, torque
//! optimisation and the combined score.
//!
//! Every function here is pure and works in `f64`; callers convert contacts from the `f32`
//! geometry stage before calling in.

pub mod dexterity;
pub mod force_closure;
pub mod grasp_matrix;
pub mod score;
pub mod torque;

pub use dexterity::{sigma_min, sigma_min_from_eigenvalues, RANK_RTOL};
pub use force_closure::{
    force_closure_residual, force_closure_residual_sq, is_force_closure, passes_eps_test, DEFAULT_EPS,
};
pub use grasp_matrix::{gram_eigen, gram_matrix, grasp_matrix, largest_eigenpair, smallest_eigenpair, wrench_sum};
pub use score::{
    combined_score, normalised_dexterity, normalised_force_closure, sigma_max_from_inverse, DatasetNormaliser,
    DexterityNormaliser, MetricsError, NormalisedMetrics, Weights,
};
pub use torque::{fix_sign, torque_eigenvector, torque_t, torque_t_sign_free, EllipsoidAxis, SIGN_TIE_TOL};

use crate::params::{in_range, InvalidParam, ParamResult};
use glam::DVec3;
use serde::{Deserialize, Serialize};

/// One point contact between a finger and the object.
///
/// `position` is relative to the object's centre of mass and `normal_inward` is the unit
/// normal pointing into the object, i.e. the direction in which the finger pushes.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Contact {
    pub position: DVec3,
    pub normal_inward: DVec3,
}

impl Contact {
    /// A contact at `position` pushing along `normal_inward` (expected to be unit length).
    pub fn new(position: DVec3, normal_inward: DVec3) -> Self {
        Self {
            position,
            normal_inward,
        }
    }
}

/// The raw (un-normalised) metrics of one bimanual grasp, as stored in the dataset.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct BimanualMetrics {
    /// Force closure residual `||G c||_2`, `c` the stacked inward normals (paper eq. 4b).
    pub fc_residual: f64,
    /// `fc_residual` squared, the quantity the published dataset reported.
    pub fc_residual_sq: f64,
    /// Smallest eigenvalue of `G G^T`, as returned by the eigen solver (may be a tiny
    /// negative number for rank-deficient grasps).
    pub ggt_min_eigenvalue: f64,
    /// Whether `G G^T >= eps I` (paper eq. 4a).
    pub force_closure_ok: bool,
    /// Dexterity: the smallest of the six singular values of `G` (0 when rank < 6).
    pub sigma_min: f64,
    /// The published code's "dexterity", the smallest singular value of `(G G^T)^-1 G`, which
    /// is `1 / sigma_max(G)` (0 for no contact).
    pub inv_sigma_max: f64,
    /// Major axis of the force ellipsoid: unit eigenvector of `G G^T` for its largest
    /// eigenvalue, sign fixed by [`fix_sign`].
    pub torque_eigenvector: [f64; 6],
    /// Torque score `0.5 + 0.5 v_z / ||v_xyz||` on the major axis, in `[0, 1]`.
    pub torque_t: f64,
    /// Sign-independent torque score `|v_z| / ||v_xyz||` on the major axis, in `[0, 1]`.
    pub torque_t_sign_free: f64,
    /// Minor axis: unit eigenvector for the smallest eigenvalue, sign fixed.
    pub torque_minor_eigenvector: [f64; 6],
    /// `t` on the minor axis.
    pub torque_minor_t: f64,
    /// Sign-free `t` on the minor axis.
    pub torque_minor_t_sign_free: f64,
}

impl BimanualMetrics {
    /// Computes every raw metric of a grasp with one eigendecomposition of `G G^T`.
    ///
    /// `eps` is the force closure threshold of eq. 4a (the schedule default is
    /// [`DEFAULT_EPS`]). An empty contact list is no grasp at all, so it gets residual 0,
    /// minimum eigenvalue 0, `sigma_min` 0, `force_closure_ok` false, a zero eigenvector and
    /// the neutral torque scores `t = 0.5`, sign-free 0.
    pub fn compute(contacts: &[Contact], eps: f64) -> BimanualMetrics {
        if contacts.is_empty() {
            return BimanualMetrics {
                fc_residual: 0.0,
                fc_residual_sq: 0.0,
                ggt_min_eigenvalue: 0.0,
                force_closure_ok: false,
                sigma_min: 0.0,
                inv_sigma_max: 0.0,
                torque_eigenvector: [0.0; 6],
                torque_t: 0.5,
                torque_t_sign_free: 0.0,
                torque_minor_eigenvector: [0.0; 6],
                torque_minor_t: 0.5,
                torque_minor_t_sign_free: 0.0,
            };
        }
        let fc_residual_sq = force_closure_residual_sq(contacts);
        let eigen = gram_eigen(&gram_matrix(contacts));
        let (lambda_min, minor) = smallest_eigenpair(&eigen);
        let (lambda_max, major) = largest_eigenpair(&eigen);
        let (v, minor) = (fix_sign(major), fix_sign(minor));
        BimanualMetrics {
            fc_residual: fc_residual_sq.sqrt(),
            fc_residual_sq,
            ggt_min_eigenvalue: lambda_min,
            force_closure_ok: passes_eps_test(lambda_min, eps),
            sigma_min: sigma_min_from_eigenvalues(lambda_min, lambda_max),
            inv_sigma_max: if lambda_max > 0.0 { 1.0 / lambda_max.sqrt() } else { 0.0 },
            torque_eigenvector: v,
            torque_t: torque_t(&v),
            torque_t_sign_free: torque_t_sign_free(&v),
            torque_minor_eigenvector: minor,
            torque_minor_t: torque_t(&minor),
            torque_minor_t_sign_free: torque_t_sign_free(&minor),
        }
    }
}

/// Stage 9, metrics.
#[derive(Clone, Debug, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct MetricsParams {
    /// Force closure holds when G G^T >= eps I (paper eq. 4a).
    pub eps: f64,
    /// Weight of the normalised force closure in the combined score (DA2 eq. 6).
    pub alpha: f64,
    /// Weight of the normalised dexterity.
    pub beta: f64,
    /// Weight of the torque score.
    pub gamma: f64,
    /// What `sigma_min(G)` is divided by for the normalised dexterity (paper eq. 12: the largest
    /// singular value over the dataset).
    pub dexterity_normaliser: DexterityNormaliser,
    /// The point the contacts' moment arms are taken about.
    pub moment_origin: MomentOrigin,
}

/// The point about which the grasp matrix takes the contacts' moment arms
/// (`metrics.moment_origin`).
#[derive(Clone, Copy, Debug, Default, Deserialize, Serialize, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub enum MomentOrigin {
    /// The object's centre of mass (DESIGN.md section 3), wherever the object frame's origin is.
    #[default]
    CentreOfMass,
    /// The object frame's origin (`object.origin`): the published code takes its arms about the
    /// origin of the frame its contacts are in, the mesh file's.
    FrameOrigin,
}

impl MomentOrigin {
    /// The point (object frame) the moment arms are taken about, for an object whose centre of
    /// mass is at `centre_of_mass` in its frame.
    pub fn point(self, centre_of_mass: glam::Vec3) -> glam::Vec3 {
        match self {
            MomentOrigin::CentreOfMass => centre_of_mass,
            MomentOrigin::FrameOrigin => glam::Vec3::ZERO,
        }
    }
}

impl Default for MetricsParams {
    fn default() -> Self {
        Self {
            eps: 0.01,
            alpha: 0.4,
            beta: 0.3,
            gamma: 0.3,
            dexterity_normaliser: DexterityNormaliser::MaxSigmaMax,
            moment_origin: MomentOrigin::CentreOfMass,
        }
    }
}

impl MetricsParams {
    /// Checks `eps`'s range and that the weights sum to one; the message names the key
    /// (`metrics.*`).
    pub fn validate(&self) -> ParamResult {
        in_range("metrics.eps", self.eps, 0.0, 1e3)?;
        Weights::new(self.alpha, self.beta, self.gamma)
            .map_err(|e| InvalidParam(format!("`metrics.alpha/beta/gamma`: {e}")))?;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn c(p: [f64; 3], n: [f64; 3]) -> Contact {
        Contact::new(DVec3::from_array(p), DVec3::from_array(n))
    }

    #[test]
    fn moment_origin_is_the_centre_of_mass_or_the_frames_origin() {
        let com = glam::Vec3::new(0.1, -0.2, 0.3);
        assert_eq!(MomentOrigin::CentreOfMass.point(com), com);
        assert_eq!(MomentOrigin::FrameOrigin.point(com), glam::Vec3::ZERO);
    }

    /// Two opposing contacts along x at +-0.5: G G^T = diag(2, 2, 2, 0, 0.5, 0.5) (force block
    /// 2 I; torque block sum |p|^2 I - p p^T), so sigma_max = sqrt(2). Taken about (0, 1, 0)
    /// their arms lengthen to |p|^2 = 1.25 and sigma_max grows.
    #[test]
    fn the_moment_origin_moves_the_arms() {
        let about_origin = [
            c([0.5, 0.0, 0.0], [-1.0, 0.0, 0.0]),
            c([-0.5, 0.0, 0.0], [1.0, 0.0, 0.0]),
        ];
        let about_y = [
            c([0.5, -1.0, 0.0], [-1.0, 0.0, 0.0]),
            c([-0.5, -1.0, 0.0], [1.0, 0.0, 0.0]),
        ];
        let (a, b) = (
            BimanualMetrics::compute(&about_origin, DEFAULT_EPS),
            BimanualMetrics::compute(&about_y, DEFAULT_EPS),
        );
        assert!(
            (a.inv_sigma_max - 0.5f64.sqrt()).abs() < 1e-12,
            "about the origin: {}",
            a.inv_sigma_max
        );
        assert!(
            b.inv_sigma_max < a.inv_sigma_max - 0.05,
            "about (0, 1, 0): {}",
            b.inv_sigma_max
        );
    }

    #[test]
    fn compute_empty_contacts_uses_documented_defaults() {
        let m = BimanualMetrics::compute(&[], DEFAULT_EPS);
        assert_eq!(m.fc_residual, 0.0, "empty: residual");
        assert_eq!(m.sigma_min, 0.0, "empty: sigma_min");
        assert!(!m.force_closure_ok, "empty: force closure must be false");
        assert_eq!(m.torque_eigenvector, [0.0; 6], "empty: eigenvector");
        assert_eq!(m.torque_t, 0.5, "empty: t");
        assert_eq!(m.torque_t_sign_free, 0.0, "empty: sign-free t");
    }

    #[test]
    fn compute_six_face_cube_grasp_matches_hand_values() {
        // G G^T = diag(6,6,6,1,1,1) (see dexterity tests): lambda_min = 1, sigma_min = 1,
        // force closure holds for eps = 0.01, and the normals cancel pairwise so fc = 0.
        let contacts = [
            c([0.5, 0.0, 0.0], [-1.0, 0.0, 0.0]),
            c([-0.5, 0.0, 0.0], [1.0, 0.0, 0.0]),
            c([0.0, 0.5, 0.0], [0.0, -1.0, 0.0]),
            c([0.0, -0.5, 0.0], [0.0, 1.0, 0.0]),
            c([0.0, 0.0, 0.5], [0.0, 0.0, -1.0]),
            c([0.0, 0.0, -0.5], [0.0, 0.0, 1.0]),
        ];
        let m = BimanualMetrics::compute(&contacts, DEFAULT_EPS);
        assert!(m.fc_residual.abs() < 1e-12, "six-face cube: fc {}", m.fc_residual);
        assert!((m.ggt_min_eigenvalue - 1.0).abs() < 1e-12, "six-face cube: lambda_min");
        assert!(
            (m.sigma_min - 1.0).abs() < 1e-12,
            "six-face cube: sigma_min {}",
            m.sigma_min
        );
        assert!(m.force_closure_ok, "six-face cube: force closure expected");
        let norm: f64 = m.torque_eigenvector.iter().map(|x| x * x).sum::<f64>().sqrt();
        assert!((norm - 1.0).abs() < 1e-12, "six-face cube: eigenvector norm {norm}");
    }

    #[test]
    fn compute_two_contact_rank_five_grasp_matches_hand_values() {
        // See torque::tests::two_contact_null_space_gives_t_one for the derivation.
        let contacts = [
            c([1.0, 0.0, 0.0], [-1.0, 0.0, 0.0]),
            c([0.0, 1.0, 0.0], [0.0, -1.0, 0.0]),
        ];
        let m = BimanualMetrics::compute(&contacts, DEFAULT_EPS);
        // G c = (-1,-1,0) force, torques p x n = 0 each: fc = sqrt(2).
        assert!((m.fc_residual - 2f64.sqrt()).abs() < 1e-12, "rank five: fc");
        assert!((m.fc_residual_sq - 2.0).abs() < 1e-12, "rank five: fc^2");
        assert_eq!(m.sigma_min, 0.0, "rank five: sigma_min must be exactly 0");
        assert!(!m.force_closure_ok, "rank five: force closure must fail");
        assert!(
            (m.torque_minor_t - 1.0).abs() < 1e-9,
            "rank five: minor t {}",
            m.torque_minor_t
        );
        assert!(
            (m.torque_minor_t_sign_free - 1.0).abs() < 1e-9,
            "rank five: minor sign-free t"
        );
        // G G^T's largest eigenvalue here is 2 + 1.5 (by hand, or numerically): 1/sqrt of it.
        let lambda_max = crate::metrics::grasp_matrix(&contacts)
            .svd(false, false)
            .singular_values
            .max()
            .powi(2);
        assert!(
            (m.inv_sigma_max - 1.0 / lambda_max.sqrt()).abs() < 1e-12,
            "rank five: 1/sigma_max"
        );
    }
}
