//! Writes the corner cases of the OpenCV PnP parity fixture
//! (tests/fixtures/pnp/corners.csv): frames of the default simulated flights
//! (world and flights from seed 2023, the default 320×240 / 82° camera),
//! observed with the default 1 px corner noise and once without, as
//! `case,id,corner,X,Y,Z,u,v,fx,fy,cx,cy` rows (world corners in metres,
//! pixels; shortest round-trip decimals). `scripts/pnp_fixture.py` turns the
//! file into OpenCV's solutions; `tests/pnp_parity.rs` compares.
//!
//! `cargo run --example pnp_corners -- tests/fixtures/pnp/corners.csv`

use std::fmt::Write as _;

use vfmbench::config::{CameraConfig, FlightConfig, WorldConfig};
use vfmbench::observe::{Detection, ProjectedObserver};
use vfmbench::rng::SeedTree;
use vfmbench::sim::flight::simulate_flight;
use vfmbench::sim::Warehouse;

/// Cases per kind: noisy single-marker, noisy multi-marker (3 or more where
/// the flights offer them), and one exact case of each.
const SINGLE: usize = 16;
const MULTI: usize = 10;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let out = std::env::args().nth(1).ok_or("usage: pnp_corners OUT.csv")?;
    let seeds = SeedTree::new(2023);
    let world = Warehouse::build(&WorldConfig::default(), &mut seeds.stream("sim/world"))?;
    let noisy = CameraConfig::default();
    let exact = CameraConfig { pixel_noise_px: 0.0, ..CameraConfig::default() };
    let (obs_noisy, obs_exact) = (ProjectedObserver::new(&noisy), ProjectedObserver::new(&exact));
    let mut cases: Vec<Vec<Detection>> = Vec::new();
    let (mut single, mut multi, mut exact_single, mut exact_multi) = (0, 0, false, false);
    'flights: for i in 0..200 {
        let flight = simulate_flight(&world, &FlightConfig::default(), &mut seeds.stream(&format!("sim/flight/{i}")), i)?;
        let mut rng = seeds.stream(&format!("sim/observe/{i}"));
        // Every 7th frame: consecutive frames are near-copies.
        for f in flight.frames.iter().step_by(7) {
            let dets = obs_noisy.observe(&world, &f.pose, &mut rng);
            let want_multi = if multi < MULTI / 2 { 3 } else { 2 };
            if dets.len() == 1 && single < SINGLE {
                single += 1;
                cases.push(dets);
            } else if dets.len() >= want_multi && multi < MULTI {
                multi += 1;
                cases.push(dets);
                let clean = obs_exact.observe(&world, &f.pose, &mut SeedTree::new(0).stream("unused"));
                if !exact_multi && clean.len() >= 2 {
                    exact_multi = true;
                    cases.push(clean);
                }
            } else if dets.len() == 1 && !exact_single {
                let clean = obs_exact.observe(&world, &f.pose, &mut SeedTree::new(0).stream("unused"));
                if clean.len() == 1 {
                    exact_single = true;
                    cases.push(clean);
                }
            }
            if single == SINGLE && multi == MULTI && exact_single && exact_multi {
                break 'flights;
            }
        }
    }
    let cam = &obs_noisy.camera;
    let mut text = String::from("case,id,corner,X,Y,Z,u,v,fx,fy,cx,cy\n");
    for (c, dets) in cases.iter().enumerate() {
        for d in dets {
            let m = &world.markers[d.id];
            for k in 0..4 {
                let (w, p) = (m.corners[k], d.corners[k]);
                writeln!(text, "{c},{},{k},{:?},{:?},{:?},{:?},{:?},{:?},{:?},{:?},{:?}", d.id, w.x, w.y, w.z, p[0], p[1], cam.fx, cam.fy, cam.cx, cam.cy)?;
            }
        }
    }
    std::fs::write(&out, text)?;
    println!("{out}: {} cases ({single} noisy single, {multi} noisy multi, exact single {exact_single}, exact multi {exact_multi})", cases.len());
    Ok(())
}
