//! Particle swarm optimisation as pure per-particle and per-swarm steps, so that particles can
//! live as ECS entities: the one driver is stage 6's systems
//! (`pipeline::systems::close_fingers`). Maximises fitness.

use crate::params::{in_range, in_range_int, ParamResult};
use rand::{Rng, SeedableRng};
use rand_pcg::Pcg64Mcg;
use serde::{Deserialize, Serialize};

/// One particle: where it is, how it moves, the best place it has seen, and its own RNG.
#[derive(Clone, Debug)]
pub struct Particle {
    pub position: Vec<f32>,
    pub velocity: Vec<f32>,
    pub best_position: Vec<f32>,
    pub best_fitness: f32,
    /// The fitness of the current position, once evaluated.
    pub fitness: f32,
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
        fitness: f32::NEG_INFINITY,
        rng,
    }
}

/// Records the fitness of the particle's current position; true when it improved its own best.
pub fn record_fitness(p: &mut Particle, fitness: f32) -> bool {
    p.fitness = fitness;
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
    /// A swarm that has not iterated yet, its best at the search box's centre `centre` with
    /// that position's fitness `start_fitness`.
    pub fn at_start(centre: Vec<f32>, start_fitness: f32) -> Self {
        Self {
            position: centre,
            fitness: start_fitness,
            start_fitness,
            iterations: 0,
            stalled: 0,
        }
    }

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

/// Particle swarm settings, shared by the palm and the joint phase.
#[derive(Clone, Debug, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct PsoParams {
    /// Particles per swarm (one swarm per grasp candidate and phase).
    pub particles: u32,
    /// Iteration budget per phase.
    pub iterations: u32,
    /// A phase stops early after this many iterations without improvement of the best.
    pub patience: u32,
    pub inertia: f32,
    pub cognitive: f32,
    pub social: f32,
    /// Half-range of the palm translation search (m).
    pub palm_translation_m: f32,
    /// Half-range of the palm rotation search (rad, axis-angle components).
    pub palm_rotation_rad: f32,
    /// Half-range of the finger joint search around the preshape (rad).
    pub joint_range_rad: f32,
    /// The palm swarm's run before the joint swarm's, or the two alternating within each
    /// iteration.
    pub phases: PsoPhases,
}

/// How the palm and the joint swarm of a grasp take turns (`close_fingers.pso.phases`).
#[derive(Clone, Copy, Debug, Default, Deserialize, Serialize, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub enum PsoPhases {
    /// The palm swarm runs to its end, then the joint swarm from the palm's best.
    #[default]
    Sequential,
    /// Each iteration moves the palm swarm with the joints at the joint swarm's best, then the
    /// joint swarm with the palm at the palm swarm's best (the Kiatos code's `SplitPSO`).
    Alternating,
}

impl Default for PsoParams {
    fn default() -> Self {
        Self {
            particles: 12,
            iterations: 12,
            patience: 4,
            inertia: 0.6,
            cognitive: 1.5,
            social: 1.5,
            palm_translation_m: 0.01,
            palm_rotation_rad: 0.15,
            joint_range_rad: 0.4,
            phases: PsoPhases::Sequential,
        }
    }
}

impl PsoParams {
    /// Checks every value's range; the message names the key (`close_fingers.pso.*`).
    pub fn validate(&self) -> ParamResult {
        in_range_int("close_fingers.pso.particles", self.particles, 1, 10_000)?;
        in_range_int("close_fingers.pso.iterations", self.iterations, 0, 10_000)?;
        in_range_int("close_fingers.pso.patience", self.patience, 0, 10_000)?;
        in_range("close_fingers.pso.inertia", self.inertia, 0.0, 2.0)?;
        in_range("close_fingers.pso.cognitive", self.cognitive, 0.0, 10.0)?;
        in_range("close_fingers.pso.social", self.social, 0.0, 10.0)?;
        in_range(
            "close_fingers.pso.palm_translation_m",
            self.palm_translation_m,
            0.0,
            0.5,
        )?;
        in_range("close_fingers.pso.palm_rotation_rad", self.palm_rotation_rad, 0.0, 3.2)?;
        in_range("close_fingers.pso.joint_range_rad", self.joint_range_rad, 0.0, 6.3)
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
    fn particle_zero_starts_at_the_centre_at_rest_and_others_inside_the_box() {
        for seed in 0..20 {
            let p0 = spawn_particle(&search(), 0, seed);
            assert_eq!(
                (p0.position.clone(), p0.velocity.clone()),
                (vec![0.0, 0.0], vec![0.0, 0.0])
            );
            let p = spawn_particle(&search(), 3, seed);
            assert!(p.position.iter().all(|x| x.abs() <= 1.0), "seed {seed}: {p:?}");
            assert_eq!(p.position, spawn_particle(&search(), 3, seed).position, "seed {seed}");
        }
    }

    #[test]
    fn moves_stay_inside_the_search_box_and_stop_on_its_walls() {
        let params = PsoParams::default();
        let mut p = spawn_particle(&search(), 5, 3);
        p.best_position = vec![10.0, -10.0];
        for _ in 0..200 {
            move_particle(&mut p, &[10.0, -10.0], &search(), &params); // pulled out of the box
            assert!(p.position.iter().all(|x| x.abs() <= 1.0 + 1e-6), "{p:?}");
        }
        assert_eq!(p.position, vec![1.0, -1.0], "the pull pins it to the corner");
        assert_eq!(p.velocity, vec![0.0, 0.0], "velocity zeroed on the walls");
    }

    #[test]
    fn record_fitness_keeps_the_best_position_seen() {
        let mut p = spawn_particle(&search(), 1, 9);
        let first = p.position.clone();
        assert!(record_fitness(&mut p, 1.0));
        p.position = vec![0.5, 0.5];
        assert!(!record_fitness(&mut p, 0.5), "worse fitness leaves the best");
        assert_eq!((p.best_position.clone(), p.best_fitness), (first, 1.0));
    }

    #[test]
    fn swarm_stops_after_patience_without_improvement_or_at_the_budget() {
        let params = PsoParams {
            iterations: 10,
            patience: 3,
            ..Default::default()
        };
        let mut best = SwarmBest::at_start(vec![0.0], 0.0);
        let worse = [0.0f32];
        let go_on: Vec<bool> = (0..4)
            .map(|_| best.update([(&worse[..], -1.0)].into_iter(), &params))
            .collect();
        assert_eq!(go_on, vec![true, true, false, false], "stalled 3 times: stop");
        let mut best = SwarmBest::at_start(vec![0.0], 0.0);
        let better = [0.5f32];
        let runs = (1..=20)
            .take_while(|i| best.update([(&better[..], *i as f32)].into_iter(), &params))
            .count();
        assert_eq!(runs, 10, "improving every time, it runs the iteration budget");
        assert_eq!(
            (best.position, best.fitness, best.start_fitness),
            (vec![0.5], 11.0, 0.0)
        );
    }
}
