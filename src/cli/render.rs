//! `vfmbench render FILE`: the experiment's first frames that show a marker
//! (`generate::frames`), written as PNGs plus `truth.json` (pose and exact
//! marker corners per frame), atomically.

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::{bail, Context, Result};

use crate::config::Source;
use crate::generate::frames::render_frames;
use crate::io::write_dir_atomic;
use crate::rng::SeedTree;

use super::shared::{bar, load_experiment};

#[derive(Debug, clap::Args)]
pub struct Args {
    /// Experiment YAML, or a bare name looked up in experiments/.
    file: String,
    /// How many frames.
    #[arg(long, default_value_t = 50)]
    frames: usize,
    /// Take every k-th frame that shows a marker.
    #[arg(long, default_value_t = 1)]
    every: usize,
    /// Output folder.
    #[arg(long, value_name = "DIR", default_value = "renders")]
    out: PathBuf,
}

pub fn run(a: Args, quiet: bool) -> Result<ExitCode> {
    if a.frames == 0 || a.every == 0 {
        bail!("--frames and --every must be at least 1");
    }
    let exp = load_experiment(&a.file)?;
    let Source::Simulate(sim) = &exp.source else { bail!("experiment `{}` reads an existing dataset; there is no world to render", exp.name) };
    let pb = bar(a.frames as u64, quiet, "render");
    let frames = render_frames(&SeedTree::new(exp.seed), sim, a.frames, a.every, &|| pb.inc(1)).context("simulating the flights")?;
    pb.finish_and_clear();
    let mut files: Vec<(String, Vec<u8>)> = Vec::new();
    let mut metas = Vec::new();
    for (k, fr) in frames.iter().enumerate() {
        let name = format!("frame_{k:05}.png");
        let mut png = Vec::new();
        fr.image.write_to(&mut std::io::Cursor::new(&mut png), image::ImageFormat::Png).map_err(|e| anyhow::anyhow!("encoding frame {k}: {e}"))?;
        metas.push(serde_json::json!({
            "image": name,
            "flight": fr.flight,
            "step": fr.step,
            "pose": fr.pose_record(),
            "markers": fr.truth.iter().map(|d| serde_json::json!({"id": d.id, "corners": d.corners})).collect::<Vec<_>>(),
        }));
        files.push((name, png));
    }
    let truth = serde_json::json!({"experiment": exp.name, "seed": exp.seed, "resolution_px": sim.camera.resolution_px, "corner_order": "clockwise from the marker's top-left, pixels (OpenCV convention: pixel centres at integers)", "frames": metas});
    files.push(("truth.json".into(), (serde_json::to_string_pretty(&truth)? + "\n").into_bytes()));
    write_dir_atomic(&a.out, &files).with_context(|| format!("writing {}", a.out.display()))?;
    say!("{}: {} frames + truth.json", a.out.display(), files.len() - 1);
    Ok(ExitCode::SUCCESS)
}
