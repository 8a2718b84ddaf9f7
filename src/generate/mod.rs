//! The simulation pipeline: experiment settings → warehouse → flights →
//! observations → feature rows → [`Dataset`]. Pure: no I/O.
//!
//! # Which frames make the dataset
//!
//! A frame enters the dataset only if the camera detects at least one marker
//! (§2: positions are predicted "wherever the aircraft's camera sees AR tags").
//! Flights are filled in flight order with a fair share: flight `i` contributes
//! its first `min(ceil(remaining / flights left), its marker frames)` marker
//! frames; a second pass tops up from the first flights that have more, so all
//! flights contribute and the total is exactly `flights.samples`. If the flights
//! together saw fewer marker frames, the simulation fails and says so.
//!
//! Observation is lazy: each flight's frames are observed in order only as far as
//! the allocation needs (in parallel up to a little over the fair share, then on
//! demand; a flight whose share would be zero even if every earlier flight met
//! its share observes nothing up front). Since a flight only ever contributes a
//! prefix of its marker frames and its noise stream is drawn frame by frame, the
//! dataset is the same as if every frame had been observed — at a third of the
//! cost, which matters when every observation is a rendered image. Frames no
//! longer needed are dropped (and regenerated from the flight's stream if they
//! are needed after all), so memory follows the samples asked for, not the
//! flights.
//!
//! Seeds: the world from stream `sim/world`, flight `i` from `sim/flight/{i}`,
//! its observation noise from `sim/observe/{i}`, its compass from `sim/compass/{i}`.
//! Flights run in parallel; the result does not depend on the thread count.
//!
//! Beside it: [`source`] gives an experiment its dataset whichever its source
//! (simulated here, or a CSV), and [`frames`] renders the experiment's frames
//! for inspection (`vfmbench render`).

pub mod frames;
pub mod source;

use rayon::prelude::*;

use crate::angle::wrap_deg_360;
use crate::config::{FeatureConfig, FlightConfig, SimConfig};
use crate::dataset::Dataset;
use crate::features::FeatureEncoder;
use crate::matrix::Matrix;
use crate::observe::{Detection, Observer};
use crate::rng::{self, SeedTree};
use crate::sim::flight::simulate_flight;
use crate::sim::geometry::Pose;
use crate::sim::{Flight, FlightFrame, SimError, Warehouse};

/// Figures about one simulation, for the run record.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct SimStats {
    pub flights: usize,
    pub flights_contributing: usize,
    pub flights_reaching_stop: usize,
    /// Camera frames of all flights.
    pub frames_simulated: usize,
    /// Frames actually observed (observation stops once a flight's share is met).
    pub frames_observed: usize,
    /// Of those, frames that saw a marker.
    pub frames_with_marker: usize,
    pub samples: usize,
    /// Mean number of markers detected per dataset row.
    pub markers_per_row: f64,
}

/// A simulated dataset and the world it came from.
#[derive(Debug, Clone)]
pub struct SimOutput {
    pub dataset: Dataset,
    pub world: Warehouse,
    pub stats: SimStats,
}

/// One frame that saw at least one marker.
struct Seen {
    step: u32,
    pose: Pose,
    dets: Vec<Detection>,
    compass_deg: Option<f64>,
}

/// What observing a flight needs besides the flight.
struct Ctx<'a> {
    world: &'a Warehouse,
    observer: &'a Observer,
    features: &'a FeatureConfig,
    flights: &'a FlightConfig,
    seeds: &'a SeedTree,
}

/// One flight being observed frame by frame.
///
/// Memory stays bounded by what the dataset needs: the frames of a flight are
/// dropped once it is exhausted, or right after simulation when its first share
/// is zero (more flights than samples), and regenerated from the flight's seed
/// stream should it be needed later; its observation streams are opened at its
/// first observation. Neither changes a number: a flight is a pure function of
/// its stream, and the streams are only ever read forward.
struct FlightObs {
    id: usize,
    frames: Option<Vec<FlightFrame>>,
    n_frames: usize,
    reached_stop: bool,
    next: usize,
    seen: Vec<Seen>,
    /// The `sim/observe/{i}` and `sim/compass/{i}` streams, once observing began.
    rngs: Option<Box<(rng::StreamRng, rng::StreamRng)>>,
}

impl FlightObs {
    fn new(id: usize, flight: Flight) -> Self {
        let (n_frames, reached_stop) = (flight.frames.len(), flight.reached_stop);
        FlightObs { id, frames: Some(flight.frames), n_frames, reached_stop, next: 0, seen: Vec::new(), rngs: None }
    }

    /// Observe further frames until `want` marker frames are known or the flight ends.
    fn pull(&mut self, ctx: &Ctx, want: usize) -> Result<(), SimError> {
        while self.seen.len() < want && self.next < self.n_frames {
            let frames = match &mut self.frames {
                Some(f) => f,
                None => {
                    let again = simulate_flight(ctx.world, ctx.flights, &mut ctx.seeds.stream(&format!("sim/flight/{}", self.id)), self.id)?;
                    self.frames.insert(again.frames)
                }
            };
            let fr = frames[self.next];
            self.next += 1;
            let rngs = self.rngs.get_or_insert_with(|| {
                Box::new((ctx.seeds.stream(&format!("sim/observe/{}", self.id)), ctx.seeds.stream(&format!("sim/compass/{}", self.id))))
            });
            let (obs_rng, compass_rng) = &mut **rngs;
            let dets = ctx.observer.observe(ctx.world, &fr.pose, obs_rng);
            if dets.is_empty() {
                continue;
            }
            let compass_deg = ctx.features.compass.then(|| wrap_deg_360(fr.pose.yaw_deg() + ctx.features.compass_noise_deg * rng::normal(compass_rng)));
            self.seen.push(Seen { step: fr.step, pose: fr.pose, dets, compass_deg });
        }
        if self.exhausted() {
            self.frames = None;
        }
        Ok(())
    }

    fn exhausted(&self) -> bool {
        self.next >= self.n_frames
    }
}

/// The share of each flight if every flight had enough marker frames:
/// `ceil(remaining / flights left)` in flight order (all zero after the first
/// `samples` flights when there are more flights than samples).
fn ideal_shares(samples: usize, count: usize) -> impl Iterator<Item = usize> {
    let mut remaining = samples;
    (0..count).map(move |i| {
        let share = remaining.div_ceil(count - i);
        remaining -= share;
        share
    })
}

/// Run the whole simulation. `on_flight` is called once per flight whose first
/// share has been observed (from worker threads), for progress reporting.
pub fn simulate(seeds: &SeedTree, sim: &SimConfig, features: &FeatureConfig, on_flight: &(dyn Fn() + Sync)) -> Result<SimOutput, SimError> {
    let world = Warehouse::build(&sim.world, &mut seeds.stream("sim/world")).map_err(SimError::Layout)?;
    let observer = Observer::new(&world, &sim.camera);
    let fc = &sim.flights;
    let ctx = Ctx { world: &world, observer: &observer, features, flights: fc, seeds };
    // A little over the fair share, observed in parallel; the rest on demand.
    // Flights whose ideal share is zero observe nothing up front (with 1000
    // flights for 60 samples, rendering 9 frames each cost 75 times the work
    // needed); the margin is at most the share itself.
    let fair = fc.samples.div_ceil(fc.count);
    let first_pull: Vec<usize> = ideal_shares(fc.samples, fc.count).map(|s| if s == 0 { 0 } else { fair + fair.min(8) }).collect();
    let mut flights: Vec<FlightObs> = (0..fc.count)
        .into_par_iter()
        .map(|i| {
            let mut f = FlightObs::new(i, simulate_flight(&world, fc, &mut seeds.stream(&format!("sim/flight/{i}")), i)?);
            f.pull(&ctx, first_pull[i])?;
            if first_pull[i] == 0 {
                f.frames = None;
            }
            on_flight();
            Ok(f)
        })
        .collect::<Result<_, SimError>>()?;

    // Fair shares in flight order, then top-ups from the first flights with more.
    let mut taken = vec![0usize; fc.count];
    let mut remaining = fc.samples;
    for i in 0..fc.count {
        let share = remaining.div_ceil(fc.count - i);
        flights[i].pull(&ctx, share)?;
        taken[i] = share.min(flights[i].seen.len());
        remaining -= taken[i];
    }
    for i in 0..fc.count {
        if remaining == 0 {
            break;
        }
        flights[i].pull(&ctx, taken[i] + remaining)?;
        let extra = (flights[i].seen.len() - taken[i]).min(remaining);
        taken[i] += extra;
        remaining -= extra;
    }
    let frames_simulated = flights.iter().map(|f| f.n_frames).sum();
    let frames_observed = flights.iter().map(|f| f.next).sum();
    let frames_with_marker: usize = flights.iter().map(|f| f.seen.len()).sum();
    if remaining > 0 {
        debug_assert!(flights.iter().all(FlightObs::exhausted));
        return Err(SimError::NotEnoughSamples { flights: fc.count, got: frames_with_marker, wanted: fc.samples });
    }
    let flights_reaching_stop = flights.iter().filter(|f| f.reached_stop).count();

    let enc = FeatureEncoder::new(features);
    let width = enc.width();
    let mut data = vec![0.0; fc.samples * width];
    let mut targets: [Vec<f64>; 4] = Default::default();
    let (mut flight_col, mut step_col) = (Vec::with_capacity(fc.samples), Vec::with_capacity(fc.samples));
    let mut observations = Vec::with_capacity(fc.samples);
    let mut contributing = 0;
    let mut markers_total = 0usize;
    let mut row = 0usize;
    for (i, f) in flights.iter().enumerate() {
        if taken[i] > 0 {
            contributing += 1;
        }
        for s in &f.seen[..taken[i]] {
            enc.encode(&s.dets, s.compass_deg, &mut data[row * width..(row + 1) * width]);
            let p = &s.pose;
            targets[0].push(p.position.x);
            targets[1].push(p.position.y);
            targets[2].push(p.position.z);
            targets[3].push(p.yaw_deg());
            flight_col.push(i as u32);
            step_col.push(s.step);
            markers_total += s.dets.len();
            observations.push(s.dets.clone());
            row += 1;
        }
    }
    debug_assert_eq!(row, fc.samples);
    let dataset = Dataset {
        feature_names: enc.names(),
        x: Matrix::from_vec(fc.samples, width, data),
        targets,
        flight: flight_col,
        step: step_col,
        observations: Some(observations),
        scene: None,
    };
    let stats = SimStats {
        flights: fc.count,
        flights_contributing: contributing,
        flights_reaching_stop,
        frames_simulated,
        frames_observed,
        frames_with_marker,
        samples: fc.samples,
        markers_per_row: markers_total as f64 / fc.samples as f64,
    };
    Ok(SimOutput { dataset, world, stats })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::{CameraConfig, FlightConfig, WorldConfig};

    fn small_sim(samples: usize, count: usize) -> SimConfig {
        SimConfig { world: WorldConfig::default(), flights: FlightConfig { count, samples, ..FlightConfig::default() }, camera: CameraConfig::default() }
    }

    #[test]
    fn exact_sample_count_every_row_sees_a_marker_and_rerun_is_identical() {
        let sim = small_sim(400, 10);
        let f = FeatureConfig::default();
        let a = simulate(&SeedTree::new(11), &sim, &f, &|| {}).unwrap();
        assert_eq!(a.dataset.len(), 400);
        for i in 0..a.dataset.len() {
            let row = a.dataset.x.row(i);
            assert!((0..27).any(|id| row[4 * id] == 1.0), "row {i} has no marker");
        }
        assert!(a.stats.flights_contributing >= 9, "{:?}", a.stats);
        let b = simulate(&SeedTree::new(11), &sim, &f, &|| {}).unwrap();
        assert_eq!(a.dataset.to_csv_string(), b.dataset.to_csv_string());
        let pool = rayon::ThreadPoolBuilder::new().num_threads(1).build().unwrap();
        let c = pool.install(|| simulate(&SeedTree::new(11), &sim, &f, &|| {}).unwrap());
        assert_eq!(a.dataset.sha256(), c.dataset.sha256());
    }

    /// Observe every frame of every flight, allocate as the module docs say, and
    /// check that the lazy simulation gave exactly those rows (flight, step and
    /// features, so the noise streams were consumed identically). Returns the
    /// marker frames per flight and the lazy run's figures.
    fn assert_lazy_equals_exhaustive(sim: &SimConfig, seeds: &SeedTree) -> (Vec<usize>, SimStats) {
        let f = FeatureConfig::default();
        let lazy = simulate(seeds, sim, &f, &|| {}).unwrap();
        let world = Warehouse::build(&sim.world, &mut seeds.stream("sim/world")).unwrap();
        let obs = Observer::new(&world, &sim.camera);
        let n = sim.flights.count;
        let mut all: Vec<Vec<(u32, Vec<Detection>)>> = Vec::new();
        for i in 0..n {
            let fl = simulate_flight(&world, &sim.flights, &mut seeds.stream(&format!("sim/flight/{i}")), i).unwrap();
            let mut r = seeds.stream(&format!("sim/observe/{i}"));
            all.push(fl.frames.iter().map(|fr| (fr.step, obs.observe(&world, &fr.pose, &mut r))).filter(|(_, d)| !d.is_empty()).collect());
        }
        let (mut taken, mut remaining) = (vec![0usize; n], sim.flights.samples);
        for i in 0..n {
            taken[i] = remaining.div_ceil(n - i).min(all[i].len());
            remaining -= taken[i];
        }
        for i in 0..n {
            let extra = (all[i].len() - taken[i]).min(remaining);
            taken[i] += extra;
            remaining -= extra;
        }
        let rows: Vec<(u32, &(u32, Vec<Detection>))> = (0..n).flat_map(|i| all[i][..taken[i]].iter().map(move |r| (i as u32, r))).collect();
        let expect: Vec<(u32, u32)> = rows.iter().map(|(i, (s, _))| (*i, *s)).collect();
        let got: Vec<(u32, u32)> = lazy.dataset.flight.iter().copied().zip(lazy.dataset.step.iter().copied()).collect();
        assert_eq!(got, expect);
        let enc = FeatureEncoder::new(&f);
        let mut row = vec![0.0; enc.width()];
        for (k, (_, (_, dets))) in rows.iter().enumerate() {
            enc.encode(dets, None, &mut row);
            assert_eq!(lazy.dataset.x.row(k), &row[..], "row {k}");
        }
        (all.iter().map(Vec::len).collect(), lazy.stats)
    }

    /// The lazy, share-bounded observation gives exactly what observing every
    /// frame and then allocating would.
    #[test]
    fn lazy_observation_equals_exhaustive_observation() {
        let mut sim = small_sim(300, 7);
        sim.camera.pixel_noise_px = 0.5; // the noise stream must be consumed identically
        let (_, stats) = assert_lazy_equals_exhaustive(&sim, &SeedTree::new(5));
        assert!(stats.frames_observed < stats.frames_simulated);
    }

    /// More flights than samples, and a camera that often sees nothing: flights
    /// whose first share is zero observe nothing up front and drop their frames;
    /// the flights that must make up for the blind ones are regenerated from
    /// their streams, and the dataset is still the exhaustive one.
    #[test]
    fn flights_dropped_and_regenerated_give_the_exhaustive_dataset() {
        let mut sim = small_sim(25, 40);
        sim.camera.min_side_px = 24.0;
        let (marker_frames, stats) = assert_lazy_equals_exhaustive(&sim, &SeedTree::new(6));
        // The test means something only if a blind flight among the first 25
        // pushed a flight past the first 25 (whose frames had been dropped) into use.
        assert!(marker_frames[..25].contains(&0), "{marker_frames:?}");
        assert_eq!(stats.samples, 25);
    }

    /// With 1000 flights for 60 samples, every flight used to observe (and in
    /// rendered mode render) up to 9 marker frames up front: 9000 for 60 needed.
    #[test]
    fn more_flights_than_samples_observe_about_what_is_needed() {
        let sim = small_sim(20, 200);
        let out = simulate(&SeedTree::new(3), &sim, &FeatureConfig::default(), &|| {}).unwrap();
        assert_eq!(out.dataset.len(), 20);
        assert!(out.stats.frames_with_marker <= 2 * 20 + 8, "{:?}", out.stats);
    }

    #[test]
    fn too_many_samples_is_an_error() {
        let sim = small_sim(1_000_000, 2);
        let e = simulate(&SeedTree::new(1), &sim, &FeatureConfig::default(), &|| {}).unwrap_err();
        assert!(matches!(e, SimError::NotEnoughSamples { .. }));
        assert!(e.to_string().contains("flights.samples"));
    }

    #[test]
    fn compass_feature_tracks_yaw() {
        let sim = small_sim(200, 5);
        let f = FeatureConfig { compass: true, compass_noise_deg: 0.0, ..FeatureConfig::default() };
        let out = simulate(&SeedTree::new(2), &sim, &f, &|| {}).unwrap();
        let d = &out.dataset;
        assert_eq!(d.feature_names.last().unwrap(), "compass_deg");
        for i in 0..d.len() {
            assert!((d.x.get(i, 108) - d.targets[3][i]).abs() < 1e-9);
        }
    }
}
