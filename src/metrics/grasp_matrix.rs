//! The grasp matrix `G` (6 x 3N), its Gram matrix `G G^T` and the wrench `G c`.

use super::Contact;
use crate::math::skew;
use glam::DMat3;
use nalgebra::{DMatrix, Matrix6, SymmetricEigen};

/// Reads entry (row, col) of a glam column-major 3x3 matrix.
fn at(m: &DMat3, row: usize, col: usize) -> f64 {
    m.col(col)[row]
}

/// The grasp matrix `G` (6 x 3N): block `i` stacks `I3` over `[p_i]x`, mapping contact
/// forces to the object wrench (force over torque about the centre of mass).
pub fn grasp_matrix(contacts: &[Contact]) -> DMatrix<f64> {
    let mut g = DMatrix::zeros(6, 3 * contacts.len());
    for (i, contact) in contacts.iter().enumerate() {
        let s = skew(contact.position);
        for r in 0..3 {
            g[(r, 3 * i + r)] = 1.0;
            for col in 0..3 {
                g[(3 + r, 3 * i + col)] = at(&s, r, col);
            }
        }
    }
    g
}

/// `G G^T` (6 x 6), accumulated contact by contact without building `G`, so it costs no
/// heap allocation. Block `i` contributes `[[I, S^T], [S, S S^T]]` with `S = [p_i]x`.
pub fn gram_matrix(contacts: &[Contact]) -> Matrix6<f64> {
    let mut m = Matrix6::zeros();
    for contact in contacts {
        let s = skew(contact.position);
        let sst = s * s.transpose();
        for r in 0..3 {
            m[(r, r)] += 1.0;
            for col in 0..3 {
                m[(r, 3 + col)] += at(&s, col, r);
                m[(3 + r, col)] += at(&s, r, col);
                m[(3 + r, 3 + col)] += at(&sst, r, col);
            }
        }
    }
    m
}

/// The net wrench `G c` with `c` the stacked inward normals: `[sum n_i ; sum p_i x n_i]`.
pub fn wrench_sum(contacts: &[Contact]) -> [f64; 6] {
    let (force, torque) = contacts
        .iter()
        .fold((glam::DVec3::ZERO, glam::DVec3::ZERO), |(f, t), c| {
            (f + c.normal_inward, t + c.position.cross(c.normal_inward))
        });
    [force.x, force.y, force.z, torque.x, torque.y, torque.z]
}

/// The symmetric eigendecomposition of a Gram matrix (nalgebra's solver, unsorted output).
pub fn gram_eigen(gram: &Matrix6<f64>) -> SymmetricEigen<f64, nalgebra::U6> {
    SymmetricEigen::new(*gram)
}

/// The smallest eigenvalue and its (unit, sign-unfixed) eigenvector. When several
/// eigenvalues are exactly equal the lowest index in nalgebra's output wins, so the result
/// is deterministic for a given input.
pub fn smallest_eigenpair(eigen: &SymmetricEigen<f64, nalgebra::U6>) -> (f64, [f64; 6]) {
    eigenpair_by(eigen, |a, b| a < b)
}

/// The largest eigenvalue and its (unit, sign-unfixed) eigenvector; ties as in
/// [`smallest_eigenpair`].
pub fn largest_eigenpair(eigen: &SymmetricEigen<f64, nalgebra::U6>) -> (f64, [f64; 6]) {
    eigenpair_by(eigen, |a, b| a > b)
}

/// The eigenpair whose eigenvalue `better` prefers over every other (first index on ties).
fn eigenpair_by(eigen: &SymmetricEigen<f64, nalgebra::U6>, better: fn(f64, f64) -> bool) -> (f64, [f64; 6]) {
    let mut k = 0;
    for i in 1..6 {
        if better(eigen.eigenvalues[i], eigen.eigenvalues[k]) {
            k = i;
        }
    }
    let col = eigen.eigenvectors.column(k);
    (eigen.eigenvalues[k], std::array::from_fn(|i| col[i]))
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use glam::DVec3;

    /// Deterministic pseudo-random contacts from a 64-bit LCG (Knuth's MMIX constants).
    pub(crate) fn lcg_contacts(n: usize, mut seed: u64) -> Vec<Contact> {
        let mut next = move || {
            seed = seed.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            ((seed >> 11) as f64 / (1u64 << 53) as f64) * 2.0 - 1.0
        };
        (0..n)
            .map(|_| {
                let p = DVec3::new(next(), next(), next()) * 0.5;
                let n = DVec3::new(next(), next(), next()).normalize();
                Contact::new(p, n)
            })
            .collect()
    }

    #[test]
    fn grasp_matrix_layout_matches_definition() {
        let c = Contact::new(DVec3::new(1.0, 2.0, 3.0), DVec3::X);
        let g = grasp_matrix(&[c]);
        assert_eq!(g.shape(), (6, 3), "single contact: shape");
        // Top block I3; bottom block [p]x = [[0,-3,2],[3,0,-1],[-2,1,0]].
        let expected = [
            [1.0, 0.0, 0.0],
            [0.0, 1.0, 0.0],
            [0.0, 0.0, 1.0],
            [0.0, -3.0, 2.0],
            [3.0, 0.0, -1.0],
            [-2.0, 1.0, 0.0],
        ];
        for r in 0..6 {
            for col in 0..3 {
                assert_eq!(g[(r, col)], expected[r][col], "single contact: entry ({r},{col})");
            }
        }
    }

    #[test]
    fn gram_matrix_equals_g_times_g_transpose_for_random_contacts() {
        for (n, seed) in [(1, 7), (2, 11), (5, 42), (9, 2024)] {
            let contacts = lcg_contacts(n, seed);
            let g = grasp_matrix(&contacts);
            let direct = &g * g.transpose();
            let gram = gram_matrix(&contacts);
            for r in 0..6 {
                for col in 0..6 {
                    assert!(
                        (gram[(r, col)] - direct[(r, col)]).abs() < 1e-12,
                        "random n={n} seed={seed}: entry ({r},{col}) {} vs {}",
                        gram[(r, col)],
                        direct[(r, col)]
                    );
                }
            }
        }
    }

    #[test]
    fn wrench_sum_equals_g_times_stacked_normals() {
        let contacts = lcg_contacts(4, 99);
        let g = grasp_matrix(&contacts);
        let c = DMatrix::from_iterator(12, 1, contacts.iter().flat_map(|c| c.normal_inward.to_array()));
        let gc = &g * c;
        let w = wrench_sum(&contacts);
        for i in 0..6 {
            assert!((w[i] - gc[i]).abs() < 1e-12, "random n=4: component {i}");
        }
    }
}
