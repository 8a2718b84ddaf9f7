//! Random flights (§2.1): 200 flights between random start and stop points, each
//! step moving the drone 5 cm along ONE world axis or turning it 5° in yaw, with
//! the small attitude and position perturbations of a real multirotor.
//!
//! # Planner
//!
//! Positions live on a lattice of `step_m` spacing anchored at the flight's start
//! point. A breadth-first search over the lattice (4-connected in x, y) gives every
//! cell's distance to the stop cell, avoiding cells within `clearance_m` of a rack
//! or a wall at the flight's lowest altitude (racks stand on the floor, so what is
//! free there is free above). The drone then walks a random shortest path: at each
//! step it picks, with probability proportional to the steps still needed, a
//! horizontal move that brings it one cell closer, a vertical move towards the stop
//! altitude, or a 5° turn towards the stop heading — a random staircase around the
//! racks. A stop point the start cannot reach is redrawn. A flight ends at its stop
//! pose (or after `max_steps`).
//!
//! # Dynamics
//!
//! The recorded (ground-truth) pose is the nominal pose plus AR(1) perturbations
//! `e ← ρ e + √(1-ρ²) σ n` of position (x, y, z), roll, pitch and yaw, and a lean
//! of `tilt_deg` into each translation (nose down moving forward, rolling towards a
//! sideways move), as a multirotor tilts to accelerate.

use rayon::prelude::*;

use crate::config::FlightConfig;
use crate::rng::{self, SeedTree, StreamRng};

use super::geometry::{wrap_deg_180, Pose, Pt3};
use super::world::Warehouse;
use super::SimError;

/// One camera frame of a flight: the step index and the true pose.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FlightFrame {
    pub step: u32,
    pub pose: Pose,
}

/// All frames of one flight, before any visibility filter.
#[derive(Debug, Clone, PartialEq)]
pub struct Flight {
    pub id: u32,
    pub frames: Vec<FlightFrame>,
    /// Whether the flight reached its stop pose (else it hit `max_steps`).
    pub reached_stop: bool,
}

/// Draws allowed when looking for a free start point or a reachable stop point.
const MAX_DRAWS: usize = 10_000;

/// Simulate `cfg.count` flights in parallel; flight `i` draws only from the
/// stream `flight/{i}` of `seeds`, so the result does not depend on thread count.
pub fn simulate_flights(world: &Warehouse, cfg: &FlightConfig, seeds: &SeedTree) -> Result<Vec<Flight>, SimError> {
    (0..cfg.count).into_par_iter().map(|i| simulate_flight(world, cfg, &mut seeds.stream(&format!("flight/{i}")), i)).collect()
}

/// The horizontal lattice of one flight: cells `origin + (i, j) · step`.
struct Lattice {
    origin: [f64; 2],
    /// Index offset: cell (i, j) is stored at `(i + i0, j + j0)`.
    i0: i64,
    j0: i64,
    nx: usize,
    ny: usize,
    step: f64,
    free: Vec<bool>,
}

impl Lattice {
    /// All lattice cells inside the hall (keeping `clearance`), with rack
    /// footprints (grown by `clearance`) blocked when `z` is below their top.
    fn new(world: &Warehouse, origin: [f64; 2], step: f64, clearance: f64, z: f64) -> Lattice {
        let [hx, hy, _] = world.hall_m;
        let lo = |o: f64| ((clearance - o) / step).ceil() as i64;
        let hi = |o: f64, h: f64| ((h - clearance - o) / step).floor() as i64;
        let (ia, ib) = (lo(origin[0]), hi(origin[0], hx));
        let (ja, jb) = (lo(origin[1]), hi(origin[1], hy));
        let nx = (ib - ia + 1).max(0) as usize;
        let ny = (jb - ja + 1).max(0) as usize;
        let mut lat = Lattice { origin, i0: -ia, j0: -ja, nx, ny, step, free: vec![true; nx * ny] };
        for v in &world.volumes {
            let grown = v.inflated(clearance);
            if z > grown.center.z + grown.half[2] {
                continue;
            }
            // Cells within the grown box's floor-plan bounding square, tested exactly.
            let r = grown.half[0].hypot(grown.half[1]);
            let (ci, cj) = ((grown.center.x - origin[0]) / step, (grown.center.y - origin[1]) / step);
            let span = (r / step).ceil() as i64 + 1;
            for i in (ci.floor() as i64 - span)..=(ci.ceil() as i64 + span) {
                for j in (cj.floor() as i64 - span)..=(cj.ceil() as i64 + span) {
                    if let Some(k) = lat.index(i, j) {
                        if grown.contains(&lat.point(i, j, grown.center.z)) {
                            lat.free[k] = false;
                        }
                    }
                }
            }
        }
        lat
    }

    fn index(&self, i: i64, j: i64) -> Option<usize> {
        let (a, b) = (i + self.i0, j + self.j0);
        (a >= 0 && b >= 0 && (a as usize) < self.nx && (b as usize) < self.ny).then(|| a as usize * self.ny + b as usize)
    }

    fn point(&self, i: i64, j: i64, z: f64) -> Pt3 {
        Pt3::new(self.origin[0] + i as f64 * self.step, self.origin[1] + j as f64 * self.step, z)
    }

    fn is_free(&self, i: i64, j: i64) -> bool {
        self.index(i, j).is_some_and(|k| self.free[k])
    }

    /// The lattice cell nearest to (x, y).
    fn cell_of(&self, x: f64, y: f64) -> (i64, i64) {
        (((x - self.origin[0]) / self.step).round() as i64, ((y - self.origin[1]) / self.step).round() as i64)
    }

    /// Breadth-first distance (in steps) of every cell to `goal`; `u32::MAX` = unreachable.
    fn distances(&self, goal: (i64, i64)) -> Vec<u32> {
        let mut dist = vec![u32::MAX; self.nx * self.ny];
        let Some(g) = self.index(goal.0, goal.1).filter(|&k| self.free[k]) else { return dist };
        dist[g] = 0;
        let mut queue = std::collections::VecDeque::from([goal]);
        while let Some((i, j)) = queue.pop_front() {
            let d = dist[self.index(i, j).expect("queued cells are inside")];
            for (di, dj) in NEIGHBOURS {
                if let Some(k) = self.index(i + di, j + dj) {
                    if self.free[k] && dist[k] == u32::MAX {
                        dist[k] = d + 1;
                        queue.push_back((i + di, j + dj));
                    }
                }
            }
        }
        dist
    }
}

const NEIGHBOURS: [(i64, i64); 4] = [(1, 0), (-1, 0), (0, 1), (0, -1)];

/// AR(1) perturbation state.
struct Wobble {
    rho: f64,
    innov: f64,
    pos: [f64; 3],
    roll: f64,
    pitch: f64,
    yaw: f64,
}

impl Wobble {
    fn new(rng: &mut StreamRng, cfg: &FlightConfig) -> Wobble {
        let rho = cfg.oscillation.correlation;
        let mut w = Wobble { rho, innov: (1.0 - rho * rho).sqrt(), pos: [0.0; 3], roll: 0.0, pitch: 0.0, yaw: 0.0 };
        // Start from the stationary distribution.
        let o = &cfg.oscillation;
        for p in &mut w.pos {
            *p = o.position_sigma_m * rng::normal(rng);
        }
        w.roll = o.attitude_sigma_deg.to_radians() * rng::normal(rng);
        w.pitch = o.attitude_sigma_deg.to_radians() * rng::normal(rng);
        w.yaw = o.yaw_sigma_deg.to_radians() * rng::normal(rng);
        w
    }

    fn step(&mut self, rng: &mut StreamRng, cfg: &FlightConfig) {
        let o = &cfg.oscillation;
        let (rho, k) = (self.rho, self.innov);
        for p in &mut self.pos {
            *p = rho * *p + k * o.position_sigma_m * rng::normal(rng);
        }
        self.roll = rho * self.roll + k * o.attitude_sigma_deg.to_radians() * rng::normal(rng);
        self.pitch = rho * self.pitch + k * o.attitude_sigma_deg.to_radians() * rng::normal(rng);
        self.yaw = rho * self.yaw + k * o.yaw_sigma_deg.to_radians() * rng::normal(rng);
    }
}

/// One flight from a random start pose to a random stop pose.
pub fn simulate_flight(world: &Warehouse, cfg: &FlightConfig, rng: &mut StreamRng, id: usize) -> Result<Flight, SimError> {
    let [hx, hy, _] = world.hall_m;
    let cl = cfg.clearance_m;
    let [zlo, zhi] = cfg.altitude_m;
    let step = cfg.step_m;
    let z_steps = ((zhi - zlo) / step).floor() as i64;

    // Start: a free point; its altitude on the lattice zlo + k·step.
    let (start, start_k) = (0..MAX_DRAWS)
        .find_map(|_| {
            let k = rng::below(rng, z_steps as u64 + 1) as i64;
            let p = Pt3::new(rng::uniform(rng, cl, hx - cl), rng::uniform(rng, cl, hy - cl), zlo + k as f64 * step);
            world.is_free(&p, cl).then_some((p, k))
        })
        .ok_or(SimError::NoFreeSpace { flight: id, what: "start" })?;
    // Stop: a point reachable from the start at the flight's lowest altitude.
    let (lat, dist, stop_k) = (0..MAX_DRAWS)
        .find_map(|_| {
            let k = rng::below(rng, z_steps as u64 + 1) as i64;
            let (x, y) = (rng::uniform(rng, cl, hx - cl), rng::uniform(rng, cl, hy - cl));
            let zmin = zlo + k.min(start_k) as f64 * step;
            let lat = Lattice::new(world, [start.x, start.y], step, cl, zmin);
            let goal = lat.cell_of(x, y);
            if !lat.is_free(goal.0, goal.1) {
                return None;
            }
            let dist = lat.distances(goal);
            let k0 = lat.index(0, 0)?;
            (dist[k0] != u32::MAX).then_some((lat, dist, k))
        })
        .ok_or(SimError::NoFreeSpace { flight: id, what: "reachable stop" })?;

    let mut yaw_deg = rng::uniform(rng, 0.0, 360.0);
    let stop_yaw_deg = rng::uniform(rng, 0.0, 360.0);
    let mut wobble = Wobble::new(rng, cfg);
    let tilt = cfg.oscillation.tilt_deg.to_radians();
    let (mut ci, mut cj, mut ck) = (0i64, 0i64, start_k);

    let record = |ci: i64, cj: i64, ck: i64, yaw_deg: f64, lean: (f64, f64), w: &Wobble, k: u32| {
        let p = lat.point(ci, cj, zlo + ck as f64 * step);
        FlightFrame {
            step: k,
            pose: Pose {
                position: Pt3::new(p.x + w.pos[0], p.y + w.pos[1], p.z + w.pos[2]),
                yaw_rad: yaw_deg.to_radians() + w.yaw,
                pitch_rad: lean.0 + w.pitch,
                roll_rad: lean.1 + w.roll,
            },
        }
    };

    let mut frames = vec![record(ci, cj, ck, yaw_deg, (0.0, 0.0), &wobble, 0)];
    let mut reached = false;
    for k in 1..=cfg.max_steps {
        let here = dist[lat.index(ci, cj).expect("the walk stays on free cells")];
        let need_z = (stop_k - ck).unsigned_abs() as usize;
        let dyaw = wrap_deg_180(stop_yaw_deg - yaw_deg);
        let need_yaw = (dyaw.abs() / cfg.yaw_step_deg).round() as usize;
        if here == 0 && need_z == 0 && need_yaw == 0 {
            reached = true;
            break;
        }
        // Horizontal moves one cell closer share the weight `here`. Unreachable
        // cells hold the sentinel u32::MAX: `checked_add` keeps them out (a plain
        // `+ 1` overflows in debug builds and wraps to 0 in release).
        let closer: Vec<(i64, i64)> = NEIGHBOURS.iter().copied().filter(|&(di, dj)| lat.index(ci + di, cj + dj).is_some_and(|n| dist[n].checked_add(1) == Some(here))).collect();
        let w_h = if closer.is_empty() { 0 } else { here as usize };
        let total = w_h + need_z + need_yaw;
        let r = rng::below(rng, total as u64) as usize;
        let mut lean = (0.0, 0.0);
        if r < w_h {
            let (di, dj) = closer[r * closer.len() / w_h];
            ci += di;
            cj += dj;
            let psi = yaw_deg.to_radians();
            let (dx, dy) = (di as f64, dj as f64);
            let fwd = dx * psi.cos() + dy * psi.sin();
            let left = -dx * psi.sin() + dy * psi.cos();
            lean = (-tilt * fwd, -tilt * left);
        } else if r < w_h + need_z {
            ck += (stop_k - ck).signum();
        } else {
            yaw_deg += dyaw.signum() * cfg.yaw_step_deg;
        }
        wobble.step(rng, cfg);
        frames.push(record(ci, cj, ck, yaw_deg, lean, &wobble, k as u32));
    }
    Ok(Flight { id: id as u32, frames, reached_stop: reached })
}
#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::OscillationConfig;
    use crate::sim::world::Warehouse;

    fn flight_cfg() -> FlightConfig {
        FlightConfig {
            count: 8,
            samples: 100,
            oscillation: OscillationConfig { position_sigma_m: 0.0, attitude_sigma_deg: 0.0, yaw_sigma_deg: 0.0, correlation: 0.8, tilt_deg: 0.0 },
            ..FlightConfig::default()
        }
    }

    fn world() -> Warehouse {
        Warehouse::build(&crate::config::fixtures::world(), &mut SeedTree::new(1).stream("world")).unwrap()
    }

    #[test]
    fn steps_move_one_axis_by_5cm_or_turn_5deg() {
        let w = world();
        let cfg = flight_cfg();
        let flights = simulate_flights(&w, &cfg, &SeedTree::new(9)).unwrap();
        assert_eq!(flights.len(), 8);
        let mut reached = 0;
        for f in &flights {
            reached += f.reached_stop as usize;
            for pair in f.frames.windows(2) {
                let (a, b) = (&pair[0].pose, &pair[1].pose);
                let dp = b.position - a.position;
                let moved: Vec<f64> = (0..3).map(|i| dp[i].abs()).filter(|&v| v > 1e-12).collect();
                let dyaw = wrap_deg_180((b.yaw_rad - a.yaw_rad).to_degrees()).abs();
                let one_axis = moved.len() == 1 && (moved[0] - 0.05).abs() < 1e-9 && dyaw < 1e-9;
                let one_turn = moved.is_empty() && (dyaw - 5.0).abs() < 1e-9;
                assert!(one_axis ^ one_turn, "step {} of flight {}: {dp:?} {dyaw}", pair[1].step, f.id);
                assert_eq!(pair[1].step, pair[0].step + 1);
            }
            for fr in &f.frames {
                assert!(w.is_free(&fr.pose.position, 0.3 - 1e-9), "flight {} step {} inside clearance", f.id, fr.step);
                let z = fr.pose.position.z;
                let [lo, hi] = cfg.altitude_m;
                assert!((lo - 1e-9..=hi + 1e-9).contains(&z));
            }
        }
        assert_eq!(reached, 8, "every flight reaches its stop point");
    }

    #[test]
    fn deterministic_and_independent_of_threads() {
        let w = world();
        let mut cfg = flight_cfg();
        cfg.oscillation = OscillationConfig { position_sigma_m: 0.01, attitude_sigma_deg: 1.0, yaw_sigma_deg: 0.5, correlation: 0.8, tilt_deg: 3.0 };
        let a = simulate_flights(&w, &cfg, &SeedTree::new(3)).unwrap();
        let pool = rayon::ThreadPoolBuilder::new().num_threads(1).build().unwrap();
        let b = pool.install(|| simulate_flights(&w, &cfg, &SeedTree::new(3)).unwrap());
        assert_eq!(a, b);
        let c = simulate_flights(&w, &cfg, &SeedTree::new(4)).unwrap();
        assert_ne!(a, c);
    }

    #[test]
    fn oscillation_has_the_configured_spread_and_lean() {
        let w = world();
        let mut cfg = flight_cfg();
        cfg.count = 20;
        cfg.oscillation = OscillationConfig { position_sigma_m: 0.0, attitude_sigma_deg: 2.0, yaw_sigma_deg: 0.0, correlation: 0.0, tilt_deg: 0.0 };
        let fl = simulate_flights(&w, &cfg, &SeedTree::new(5)).unwrap();
        let rolls: Vec<f64> = fl.iter().flat_map(|f| f.frames.iter().map(|fr| fr.pose.roll_rad.to_degrees())).collect();
        let sd = (rolls.iter().map(|r| r * r).sum::<f64>() / rolls.len() as f64).sqrt();
        assert!((sd - 2.0).abs() < 0.1, "roll sd {sd}");
        // With lean only, moving forward pitches the nose down by tilt_deg.
        cfg.oscillation = OscillationConfig { position_sigma_m: 0.0, attitude_sigma_deg: 0.0, yaw_sigma_deg: 0.0, correlation: 0.0, tilt_deg: 3.0 };
        let fl = simulate_flights(&w, &cfg, &SeedTree::new(5)).unwrap();
        for f in &fl {
            for pair in f.frames.windows(2) {
                let dp = pair[1].pose.position - pair[0].pose.position;
                let psi = pair[1].pose.yaw_rad;
                let fwd = (dp.x * psi.cos() + dp.y * psi.sin()) / 0.05;
                assert!((pair[1].pose.pitch_rad.to_degrees() + 3.0 * fwd).abs() < 1e-9);
            }
        }
    }
}
