//! Particle swarm optimisation, as pure per-particle steps so that particles can live as ECS
//! entities, plus a plain driver over a closure for tests and benches. Maximises fitness.

use crate::schedule::PsoParams;
use rand::{Rng, SeedableRng};
use rand_pcg::Pcg64Mcg;

/// One particle: where it is, how it moves, the best place it has seen, and its own RNG.
#[derive(Clone, Debug)]
pub struct Particle {
    pub position: Vec<f32>,
    pub velocity: Vec<f32>,
    pub best_position: Vec<f32>,
    pub best_fitness: f32,
    pub rng: Pcg64Mcg,
}

/// The search box of one swarm: `centre +- half_range` per dimension.
#[derive(Clone, Debug, PartialEq)]
pub struct SearchBox {
    pub centre: Vec<f32>,
    pub half_range: Vec<f32>,
}

impl SearchBox {
    /// `x` kept inside dimension `d`; never panics, even on a NaN bound (`f32::clamp` would).
    fn clamp(&self, d: usize, x: f32) -> f32 {
        x.max(self.centre[d] - self.half_range[d])
            .min(self.centre[d] + self.half_range[d])
    }
}

/// A new particle. Particle 0 starts exactly at the centre (the unrefined pose) with no
/// velocity, so the swarm's best can never be worse than the start.
pub fn spawn_particle(search: &SearchBox, index: usize, seed: u64) -> Particle {
    let mut rng = Pcg64Mcg::seed_from_u64(seed);
    let n = search.centre.len();
    let (position, velocity) = if index == 0 {
        (search.centre.clone(), vec![0.0; n])
    } else {
        let position = (0..n)
            .map(|d| search.centre[d] + search.half_range[d] * (2.0 * rng.random::<f32>() - 1.0))
            .collect();
        let velocity = (0..n)
            .map(|d| 0.25 * search.half_range[d] * (2.0 * rng.random::<f32>() - 1.0))
            .collect();
        (position, velocity)
    };
    Particle {
        best_position: position.clone(),
        position,
        velocity,
        best_fitness: f32::NEG_INFINITY,
        rng,
    }
}

/// Records the fitness of the particle's current position; true when it improved its own best.
pub fn record_fitness(p: &mut Particle, fitness: f32) -> bool {
    if fitness > p.best_fitness {
        p.best_fitness = fitness;
        p.best_position.clone_from(&p.position);
        true
    } else {
        false
    }
}

/// The standard velocity update toward the personal and the swarm's best, then a move clamped
/// to the search box (velocity zeroed on the walls).
pub fn move_particle(p: &mut Particle, swarm_best: &[f32], search: &SearchBox, params: &PsoParams) {
    for d in 0..p.position.len() {
        let (r1, r2) = (p.rng.random::<f32>(), p.rng.random::<f32>());
        let v = params.inertia * p.velocity[d]
            + params.cognitive * r1 * (p.best_position[d] - p.position[d])
            + params.social * r2 * (swarm_best[d] - p.position[d]);
        let x = search.clamp(d, p.position[d] + v);
        p.velocity[d] = if x == p.position[d] + v { v } else { 0.0 };
        p.position[d] = x;
    }
}

/// A swarm's shared state: the best position found and when it last improved.
#[derive(Clone, Debug)]
pub struct SwarmBest {
    pub position: Vec<f32>,
    pub fitness: f32,
    pub start_fitness: f32,
    pub iterations: u32,
    pub stalled: u32,
}

impl SwarmBest {
    /// Folds one iteration's particle bests in; returns whether the swarm should go on.
    pub fn update<'a>(&mut self, particle_bests: impl Iterator<Item = (&'a [f32], f32)>, params: &PsoParams) -> bool {
        let mut improved = false;
        for (pos, f) in particle_bests {
            if f > self.fitness {
                self.fitness = f;
                self.position.clear();
                self.position.extend_from_slice(pos);
                improved = true;
            }
        }
        self.iterations += 1;
        self.stalled = if improved { 0 } else { self.stalled + 1 };
        self.iterations <= params.iterations && self.stalled < params.patience.max(1)
    }
}

/// Result of [`optimise`].
#[derive(Clone, Debug)]
pub struct PsoOutcome {
    pub best_position: Vec<f32>,
    pub best_fitness: f32,
    pub start_fitness: f32,
    pub iterations: u32,
}

/// Runs a whole swarm over `fitness`, sequentially; the ECS pipeline runs the same steps with
/// particles as entities.
pub fn optimise(fitness: impl Fn(&[f32]) -> f32, search: &SearchBox, params: &PsoParams, seed: u64) -> PsoOutcome {
    let mut particles: Vec<Particle> = (0..params.particles as usize)
        .map(|i| spawn_particle(search, i, seed ^ (i as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15)))
        .collect();
    let start_fitness = fitness(&search.centre);
    let mut best = SwarmBest {
        position: search.centre.clone(),
        fitness: start_fitness,
        start_fitness,
        iterations: 0,
        stalled: 0,
    };
    loop {
        for p in &mut particles {
            let f = fitness(&p.position);
            record_fitness(p, f);
        }
        let go_on = best.update(
            particles.iter().map(|p| (p.best_position.as_slice(), p.best_fitness)),
            params,
        );
        if !go_on {
            break;
        }
        for p in &mut particles {
            move_particle(p, &best.position, search, params);
        }
    }
    PsoOutcome {
        best_position: best.position,
        best_fitness: best.fitness,
        start_fitness,
        iterations: best.iterations,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn search() -> SearchBox {
        SearchBox {
            centre: vec![0.0, 0.0],
            half_range: vec![1.0, 1.0],
        }
    }

    #[test]
    fn finds_the_peak_of_a_smooth_bowl() {
        let f = |x: &[f32]| -((x[0] - 0.3).powi(2) + (x[1] + 0.5).powi(2));
        let params = PsoParams {
            particles: 16,
            iterations: 60,
            patience: 20,
            ..Default::default()
        };
        let out = optimise(f, &search(), &params, 7);
        assert!(
            (out.best_position[0] - 0.3).abs() < 0.05 && (out.best_position[1] + 0.5).abs() < 0.05,
            "{out:?}"
        );
    }

    #[test]
    fn never_returns_worse_than_the_start() {
        // A needle at the centre: every other point is worse than the start.
        for seed in 0..20 {
            let f = |x: &[f32]| {
                if x.iter().all(|v| *v == 0.0) {
                    1.0
                } else {
                    -x[0].abs() - x[1].abs()
                }
            };
            let out = optimise(f, &search(), &PsoParams::default(), seed);
            assert!(out.best_fitness >= out.start_fitness, "seed {seed}: {out:?}");
            assert_eq!(out.best_position, vec![0.0, 0.0], "seed {seed}");
        }
    }

    #[test]
    fn stays_inside_the_search_box() {
        let f = |x: &[f32]| x[0] + x[1]; // pushes to the corner
        let out = optimise(f, &search(), &PsoParams::default(), 3);
        assert!(out.best_position.iter().all(|v| v.abs() <= 1.0 + 1e-6), "{out:?}");
    }

    #[test]
    fn same_seed_same_result() {
        let f = |x: &[f32]| -(x[0] * x[0] + x[1] * x[1]).sqrt() + (5.0 * x[0]).sin();
        let a = optimise(f, &search(), &PsoParams::default(), 11);
        let b = optimise(f, &search(), &PsoParams::default(), 11);
        assert_eq!(a.best_position, b.best_position);
    }
}
