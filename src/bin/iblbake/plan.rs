//! `iblbake plan`: Print what a glTF scene (.gltf or .glb) needs baked, and why.

use super::common::scene_plan;
use iblbake::NonFinitePolicy;
use std::path::PathBuf;

/// The arguments of `iblbake plan`.
#[derive(clap::Args)]
pub struct PlanArgs {
    /// The scene.
    pub scene: PathBuf,
    /// The environment is also seen as the background (the skybox is needed).
    #[arg(long)]
    pub background: bool,
    /// Display face size: the skybox's, and the largest chain base.
    #[arg(long, default_value_t = 256)]
    pub size: usize,
    /// The environment: the plan also says how far its sun is from the scene's
    /// directional light, and the --rotate value that lines them up.
    #[arg(long)]
    pub env: Option<PathBuf>,
    /// Machine-readable output.
    #[arg(long)]
    pub json: bool,
}

/// Runs `iblbake plan`.
pub fn run(args: PlanArgs) -> Result<(), String> {
    let PlanArgs {
        scene,
        background,
        size,
        env,
        json,
    } = args;
    let settings = iblbake::plan::Settings {
        background,
        size,
        ..Default::default()
    };
    let mut plan = scene_plan(&scene, settings)?;
    if let Some(path) = &env {
        let loaded =
            iblbake::input::load(path, NonFinitePolicy::Refuse).map_err(|e| e.to_string())?;
        plan.sun
            .with_environment(&path.display().to_string(), &loaded.env);
    }
    if json {
        println!(
            "{}",
            serde_json::to_string_pretty(&plan).map_err(|e| e.to_string())?
        );
    } else {
        print!("{}", plan.to_text());
    }
    Ok(())
}
