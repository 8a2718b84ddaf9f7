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
//! pose (or after `max_steps`). The lattice is bounded: a hall/step ratio whose
//! lattice would exceed [`MAX_PLANNER_CELLS`] cells is an error, not an allocation.
//!
//! # Dynamics
//!
//! The recorded (ground-truth) pose is the nominal pose plus AR(1) perturbations
//! `e ← ρ e + √(1-ρ²) σ n` of position (x, y, z), roll, pitch and yaw, and a lean
//! of `tilt_deg` into each translation (nose down moving forward, rolling towards a
//! sideways move), as a multirotor tilts to accelerate.

use rayon::prelude::*;

use crate::angle::wrap_deg_180;
use crate::rng::{self, SeedTree, StreamRng};
use crate::sim::settings::FlightConfig;

use super::geometry::{Pose, Pt3};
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

/// Most cells a flight's planner lattice may hold. The planner allocates 5 bytes
/// per cell (a free flag and a `u32` distance) per flight being planned, and
/// every stop draw costs a pass over all cells, so time and memory grow with it:
/// 4,000,000 cells is 2000 × 2000, about a 100 m × 100 m hall at the default 5 cm step (20 MB per
/// worker thread); the paper's hall has 54,621. The configuration check refuses
/// experiments above it (`config`), and [`simulate_flight`] returns
/// [`SimError::PlannerGrid`] rather than allocating.
pub const MAX_PLANNER_CELLS: u64 = 4_000_000;

/// Cells of the planner lattice along one hall side of `h` metres: the lattice
/// points at `step` spacing inside `[clearance, h - clearance]`,
/// `⌊(h - 2·clearance) / step⌋ + 1` (0 if the clearance leaves no room). An
/// upper bound for every anchor point; a float, so it never overflows.
pub fn planner_side_cells(h: f64, step: f64, clearance: f64) -> f64 {
    let free = h - 2.0 * clearance;
    if free < 0.0 {
        0.0
    } else {
        (free / step).floor() + 1.0
    }
}

/// Upper bound on the cells of every flight's planner lattice (see
/// [`planner_side_cells`]): the number checked against [`MAX_PLANNER_CELLS`].
pub fn planner_cells(hall_m: [f64; 3], step: f64, clearance: f64) -> f64 {
    planner_side_cells(hall_m[0], step, clearance) * planner_side_cells(hall_m[1], step, clearance)
}

/// The planner lattice of `hall_m`, `step` and `clearance`, or the error saying it exceeds the limit.
fn check_planner_grid(hall_m: [f64; 3], step: f64, clearance: f64) -> Result<(), SimError> {
    let cells = planner_cells(hall_m, step, clearance);
    // NaN (a NaN step from a caller that skipped the config check) is refused too.
    if cells.is_nan() || cells > MAX_PLANNER_CELLS as f64 {
        return Err(SimError::PlannerGrid { cells, limit: MAX_PLANNER_CELLS });
    }
    Ok(())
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

/// Largest lattice index magnitude handled (beyond it an `f64` no longer holds
/// every integer; far beyond any lattice that passes [`MAX_PLANNER_CELLS`]).
const MAX_INDEX: f64 = (1u64 << 52) as f64;

impl Lattice {
    /// All lattice cells inside the hall (keeping `clearance`), with rack
    /// footprints (grown by `clearance`) blocked when `z` is below their top.
    /// Refuses a lattice of more than [`MAX_PLANNER_CELLS`] cells (plus one row
    /// and column of rounding slack over the closed-form bound the callers check).
    fn new(world: &Warehouse, origin: [f64; 2], step: f64, clearance: f64, z: f64) -> Result<Lattice, SimError> {
        let [hx, hy, _] = world.hall_m;
        let too_big = || SimError::PlannerGrid { cells: planner_cells(world.hall_m, step, clearance), limit: MAX_PLANNER_CELLS };
        // First and last index along one axis, computed in floats and cast only once
        // known to be small (an `as` cast would saturate, and `ib - ia + 1` overflow).
        let range = |o: f64, h: f64| {
            let (a, b) = (((clearance - o) / step).ceil(), ((h - clearance - o) / step).floor());
            (a.abs() <= MAX_INDEX && b.abs() <= MAX_INDEX).then_some((a as i64, b as i64))
        };
        let ((ia, ib), (ja, jb)) = range(origin[0], hx).zip(range(origin[1], hy)).ok_or_else(too_big)?;
        let len = |a: i64, b: i64| if b >= a { (b - a + 1) as u64 } else { 0 };
        let (nx, ny) = (len(ia, ib), len(ja, jb));
        let cells = nx.checked_mul(ny).filter(|&c| c <= MAX_PLANNER_CELLS + nx + ny + 1).ok_or_else(too_big)?;
        let (nx, ny, cells) = (nx as usize, ny as usize, cells as usize);
        let mut lat = Lattice { origin, i0: -ia, j0: -ja, nx, ny, step, free: vec![true; cells] };
        if cells == 0 {
            return Ok(lat);
        }
        for v in &world.volumes {
            let grown = v.inflated(clearance);
            if z > grown.center.z + grown.half[2] {
                continue;
            }
            // Cells within the grown box's floor-plan bounding square (clipped to
            // the lattice, so the loop never outgrows it), tested exactly.
            let r = grown.half[0].hypot(grown.half[1]);
            let (ci, cj) = ((grown.center.x - origin[0]) / step, (grown.center.y - origin[1]) / step);
            let span = (r / step).ceil() + 1.0;
            let (Some((i_lo, i_hi)), Some((j_lo, j_hi))) =
                (clip(ci.floor() - span, ci.ceil() + span, ia, ib), clip(cj.floor() - span, cj.ceil() + span, ja, jb))
            else {
                continue;
            };
            for i in i_lo..=i_hi {
                for j in j_lo..=j_hi {
                    if let Some(k) = lat.index(i, j) {
                        if grown.contains(&lat.point(i, j, grown.center.z)) {
                            lat.free[k] = false;
                        }
                    }
                }
            }
        }
        Ok(lat)
    }

    fn index(&self, i: i64, j: i64) -> Option<usize> {
        let (a, b) = (i.checked_add(self.i0)?, j.checked_add(self.j0)?);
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

/// The integers of `[lo, hi]` (floats) that lie in `[a, b]`, if any.
fn clip(lo: f64, hi: f64, a: i64, b: i64) -> Option<(i64, i64)> {
    let (lo, hi) = (lo.max(a as f64), hi.min(b as f64));
    (lo <= hi).then_some((lo as i64, hi as i64))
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
    check_planner_grid(world.hall_m, step, cl)?;
    // Clamped before the cast: an inverted band (zhi < zlo) or a huge ratio must
    // not wrap `z_steps + 1` below; valid settings give a small non-negative count.
    let z_steps = ((zhi - zlo) / step).floor().clamp(0.0, MAX_INDEX) as i64;

    // Start: a free point; its altitude on the lattice zlo + k·step.
    let (start, start_k) = (0..MAX_DRAWS)
        .find_map(|_| {
            let k = rng::below(rng, z_steps as u64 + 1) as i64;
            let p = Pt3::new(rng::uniform(rng, cl, hx - cl), rng::uniform(rng, cl, hy - cl), zlo + k as f64 * step);
            world.is_free(&p, cl).then_some((p, k))
        })
        .ok_or(SimError::NoFreeSpace { flight: id, what: "start" })?;
    // Stop: a point reachable from the start at the flight's lowest altitude.
    let mut found = None;
    for _ in 0..MAX_DRAWS {
        let k = rng::below(rng, z_steps as u64 + 1) as i64;
        let (x, y) = (rng::uniform(rng, cl, hx - cl), rng::uniform(rng, cl, hy - cl));
        let zmin = zlo + k.min(start_k) as f64 * step;
        let lat = Lattice::new(world, [start.x, start.y], step, cl, zmin)?;
        let goal = lat.cell_of(x, y);
        if !lat.is_free(goal.0, goal.1) {
            continue;
        }
        let dist = lat.distances(goal);
        if lat.index(0, 0).is_some_and(|k0| dist[k0] != u32::MAX) {
            found = Some((lat, dist, k));
            break;
        }
    }
    let (lat, dist, stop_k) = found.ok_or(SimError::NoFreeSpace { flight: id, what: "reachable stop" })?;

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
        // Step weights in u64: each is below 2^53 (`z_steps` is clamped, and so is
        // `need_yaw`, which a tiny `yaw_step_deg` such as 1e-20 would otherwise
        // saturate to usize::MAX and overflow the sum below).
        let need_z = (stop_k - ck).unsigned_abs();
        let dyaw = wrap_deg_180(stop_yaw_deg - yaw_deg);
        let need_yaw = (dyaw.abs() / cfg.yaw_step_deg).round().min(MAX_INDEX) as u64;
        if here == 0 && need_z == 0 && need_yaw == 0 {
            reached = true;
            break;
        }
        // Horizontal moves one cell closer share the weight `here`. Unreachable
        // cells hold the sentinel u32::MAX: `checked_add` keeps them out (a plain
        // `+ 1` overflows in debug builds and wraps to 0 in release).
        let closer: Vec<(i64, i64)> =
            NEIGHBOURS.iter().copied().filter(|&(di, dj)| lat.index(ci + di, cj + dj).is_some_and(|n| dist[n].checked_add(1) == Some(here))).collect();
        let w_h = if closer.is_empty() { 0 } else { u64::from(here) };
        let total = w_h + need_z + need_yaw;
        let r = rng::below(rng, total);
        let mut lean = (0.0, 0.0);
        if r < w_h {
            let (di, dj) = closer[(r * closer.len() as u64 / w_h) as usize];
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
    use crate::sim::settings::OscillationConfig;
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
        Warehouse::build(&crate::sim::settings::fixtures::world(), &mut SeedTree::new(1).stream("world")).unwrap()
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

    /// `flights.step_m: 1e-9` used to overflow `nx * ny` and abort the process
    /// allocating 6e18 bytes; a 1000 m hall at 5 cm cost 2 GB per thread.
    #[test]
    fn a_planner_grid_beyond_the_limit_is_an_error_not_an_allocation() {
        let w = world();
        let cfg = FlightConfig { step_m: 1e-9, ..flight_cfg() };
        let e = simulate_flight(&w, &cfg, &mut SeedTree::new(1).stream("f"), 0).unwrap_err();
        assert!(matches!(e, SimError::PlannerGrid { limit: MAX_PLANNER_CELLS, .. }), "{e:?}");
        assert!(e.to_string().contains("flights.step_m"), "{e}");
        let big = crate::sim::settings::WorldConfig { hall_m: [1000.0, 1000.0, 5.0], ..crate::sim::settings::fixtures::world() };
        let w = Warehouse::build(&big, &mut SeedTree::new(1).stream("world")).unwrap();
        let e = simulate_flight(&w, &flight_cfg(), &mut SeedTree::new(1).stream("f"), 0).unwrap_err();
        assert!(matches!(e, SimError::PlannerGrid { cells, .. } if cells > 3.9e8), "{e:?}");
        // The paper's hall is far below the limit; the limit is about 100 m x 100 m at 5 cm.
        assert_eq!(planner_cells([10.0, 15.0, 5.0], 0.05, 0.3), 189.0 * 289.0);
        assert!(planner_cells([100.55, 100.55, 5.0], 0.05, 0.3) <= MAX_PLANNER_CELLS as f64);
        assert!(planner_cells([100.6, 100.6, 5.0], 0.05, 0.3) > MAX_PLANNER_CELLS as f64);
        assert_eq!(planner_cells([10.0, 15.0, 5.0], 0.05, 5.5), 0.0);
        assert!(check_planner_grid([10.0, 15.0, 5.0], f64::NAN, 0.3).is_err());
    }

    /// `yaw_step_deg: 1e-20` (inside its documented range (0, 90]) made
    /// `need_yaw` saturate to usize::MAX, and the step weights' sum overflowed
    /// (a panic with overflow checks on). The turns are now weighted at most 2^52.
    #[test]
    fn a_tiny_yaw_step_does_not_overflow_the_step_weights() {
        let w = world();
        let cfg = FlightConfig { yaw_step_deg: 1e-20, max_steps: 40, ..flight_cfg() };
        let f = simulate_flight(&w, &cfg, &mut SeedTree::new(4).stream("f"), 0).unwrap();
        assert_eq!(f.frames.len(), 41);
        assert!(!f.reached_stop);
    }

    /// The closed-form bound the configuration checks is never below a real lattice.
    #[test]
    fn the_closed_form_bound_covers_every_lattice() {
        let w = world();
        let mut rng = SeedTree::new(2).stream("origins");
        for &(step, cl) in &[(0.05, 0.3), (0.037, 0.0), (0.1, 1.25), (0.013, 0.45)] {
            let bound = planner_cells(w.hall_m, step, cl);
            for _ in 0..200 {
                let o = [rng::uniform(&mut rng, cl, w.hall_m[0] - cl), rng::uniform(&mut rng, cl, w.hall_m[1] - cl)];
                let lat = Lattice::new(&w, o, step, cl, 1.0).unwrap();
                assert!((lat.nx * lat.ny) as f64 <= bound, "step {step} clearance {cl} origin {o:?}: {} x {} > {bound}", lat.nx, lat.ny);
            }
        }
    }

    /// Rack blocking visits only the cells of each rack's bounding square that lie on
    /// the lattice; the result is the exhaustive test of every cell.
    #[test]
    fn rack_blocking_equals_an_exhaustive_test_of_every_cell() {
        let w = world();
        let cl = 0.3;
        for (o, z) in [([0.9, 0.9], 1.0), ([5.03, 7.41], 1.5), ([9.6, 14.2], 1.0), ([4.0, 3.0], 2.6)] {
            let lat = Lattice::new(&w, o, 0.05, cl, z).unwrap();
            let mut blocked = 0;
            for i in -lat.i0..(lat.nx as i64 - lat.i0) {
                for j in -lat.j0..(lat.ny as i64 - lat.j0) {
                    let exhaustive = w.volumes.iter().map(|v| v.inflated(cl)).any(|g| z <= g.center.z + g.half[2] && g.contains(&lat.point(i, j, g.center.z)));
                    assert_eq!(lat.is_free(i, j), !exhaustive, "cell ({i}, {j}) from {o:?} at z {z}");
                    blocked += exhaustive as usize;
                }
            }
            assert_eq!(blocked > 0, z < 2.3, "racks block at z {z}: {blocked}");
        }
    }

    /// A lattice of a few cells with a tiny step (the clearance leaving 0.1 µm of
    /// room) used to walk each rack's whole bounding square at that step — about
    /// 10^19 cells, a hang; the walk is now clipped to the lattice.
    #[test]
    fn a_tiny_lattice_with_a_tiny_step_does_not_walk_the_racks_bounding_squares() {
        let mut w = world();
        w.hall_m = [10.0, 10.0, 5.0];
        let cl = 5.0 - 5e-8;
        let step = 1e-9;
        assert!(planner_cells(w.hall_m, step, cl) <= 101.0 * 101.0);
        let lat = Lattice::new(&w, [5.0, 5.0], step, cl, 1.0).unwrap();
        assert!(lat.nx * lat.ny <= 101 * 101 && lat.nx * lat.ny > 0);
        // Every rack grown by ~5 m covers the hall's centre.
        assert!(!lat.is_free(0, 0));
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
