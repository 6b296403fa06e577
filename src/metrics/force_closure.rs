//! Force closure (paper eq. 4): the residual `||G c||_2` and the test `G G^T >= eps I`.

use super::grasp_matrix::{gram_eigen, gram_matrix, smallest_eigenpair, wrench_sum};
use super::Contact;

/// The schedule's default force closure threshold `eps` of eq. 4a.
pub const DEFAULT_EPS: f64 = 0.01;

/// `||G c||_2^2`, the squared norm of the net wrench when every finger pushes with unit
/// force along its inward normal (the value the published dataset reported).
pub fn force_closure_residual_sq(contacts: &[Contact]) -> f64 {
    wrench_sum(contacts).iter().map(|x| x * x).sum()
}

/// `||G c||_2` (eq. 4b): zero when the unit normal forces balance in force and torque.
pub fn force_closure_residual(contacts: &[Contact]) -> f64 {
    force_closure_residual_sq(contacts).sqrt()
}

/// Whether a Gram matrix with smallest eigenvalue `min_eigenvalue` satisfies
/// `G G^T >= eps I`, which holds exactly when that eigenvalue is at least `eps`.
/// A NaN eigenvalue fails.
pub fn passes_eps_test(min_eigenvalue: f64, eps: f64) -> bool {
    min_eigenvalue >= eps
}

/// Whether `G G^T >= eps I` (eq. 4a) for these contacts; an empty contact list never passes.
pub fn is_force_closure(contacts: &[Contact], eps: f64) -> bool {
    if contacts.is_empty() {
        return false;
    }
    let (lambda_min, _) = smallest_eigenpair(&gram_eigen(&gram_matrix(contacts)));
    passes_eps_test(lambda_min, eps)
}

#[cfg(test)]
mod tests {
    use super::*;
    use glam::DVec3;

    #[test]
    fn two_opposing_contacts_on_unit_cube_have_zero_residual() {
        // n_1 + n_2 = 0 and p_i x n_i = 0 (p parallel to n), so G c = 0.
        let contacts = [
            Contact::new(DVec3::new(0.5, 0.0, 0.0), DVec3::new(-1.0, 0.0, 0.0)),
            Contact::new(DVec3::new(-0.5, 0.0, 0.0), DVec3::new(1.0, 0.0, 0.0)),
        ];
        assert_eq!(force_closure_residual(&contacts), 0.0, "two opposing: fc");
        assert_eq!(force_closure_residual_sq(&contacts), 0.0, "two opposing: fc^2");
        // G G^T has a zero eigenvalue (no torque about x can be resisted): not closure.
        assert!(!is_force_closure(&contacts, DEFAULT_EPS), "two opposing: eps test");
    }

    #[test]
    fn four_contacts_pushing_down_have_residual_four() {
        // All on the top face z = 0.5 at (+-0.25, +-0.25), pushing along -z.
        // Force sum = (0,0,-4); p x n = (-p_y, p_x, 0) cancels over the symmetric set.
        // Hence ||G c|| = 4 and ||G c||^2 = 16.
        let contacts: Vec<Contact> = [(0.25, 0.25), (-0.25, 0.25), (0.25, -0.25), (-0.25, -0.25)]
            .into_iter()
            .map(|(x, y)| Contact::new(DVec3::new(x, y, 0.5), DVec3::new(0.0, 0.0, -1.0)))
            .collect();
        let w = wrench_sum(&contacts);
        assert_eq!(w, [0.0, 0.0, -4.0, 0.0, 0.0, 0.0], "four pushing down: wrench");
        assert!((force_closure_residual(&contacts) - 4.0).abs() < 1e-12, "four down: fc");
        assert!(
            (force_closure_residual_sq(&contacts) - 16.0).abs() < 1e-12,
            "four: fc^2"
        );
    }

    #[test]
    fn three_contacts_same_direction_off_axis_have_residual_three() {
        // Pushing along +x at (0,0,0), (0,0.5,0), (0,-0.5,0): force (3,0,0);
        // torques (0,0,-0.5) + (0,0,0.5) + 0 cancel, so ||G c|| = 3.
        let contacts: Vec<Contact> = [0.0, 0.5, -0.5]
            .into_iter()
            .map(|y| Contact::new(DVec3::new(0.0, y, 0.0), DVec3::X))
            .collect();
        assert!((force_closure_residual(&contacts) - 3.0).abs() < 1e-12, "three +x: fc");
    }

    #[test]
    fn single_contact_fails_eps_test() {
        let contacts = [Contact::new(DVec3::new(0.5, 0.0, 0.0), -DVec3::X)];
        assert!(!is_force_closure(&contacts, DEFAULT_EPS), "single contact: eps test");
        assert!(!is_force_closure(&[], DEFAULT_EPS), "empty: eps test");
    }

    #[test]
    fn eps_threshold_is_inclusive() {
        assert!(passes_eps_test(0.01, 0.01), "lambda == eps passes");
        assert!(!passes_eps_test(0.0099, 0.01), "lambda < eps fails");
        assert!(!passes_eps_test(f64::NAN, 0.01), "NaN fails");
    }
}
