//! `iblbake lut`: Bake only the split-sum BRDF LUT (.ktx2 or .exr by the output's extension).

use super::common::write_file;
use iblbake::{encode::code::Language, encode::Precision, output, GeometryTerm};
use std::path::PathBuf;

/// The arguments of `iblbake lut`.
#[derive(clap::Args)]
pub struct LutArgs {
    /// Output file.
    #[arg(short, long, default_value = "brdf_lut.ktx2")]
    pub out: PathBuf,
    /// Width and height.
    #[arg(long, default_value_t = 128)]
    pub size: usize,
    /// Samples per texel of the sampled estimator (default: the deterministic quadrature).
    #[arg(long)]
    pub samples: Option<u32>,
    /// Geometry term.
    #[arg(long, value_enum, default_value = "smith-ggx-correlated")]
    pub geometry: GeometryTerm,
    /// KTX2 texel precision (half or float32).
    #[arg(long, value_enum, default_value = "half")]
    pub precision: Precision,
    /// Write source code instead of an image: a Rust or C array with its size and
    /// conventions in comments.
    #[arg(long, value_enum)]
    pub emit: Option<Language>,
}

/// Runs `iblbake lut`.
pub fn run(args: LutArgs) -> Result<(), String> {
    let LutArgs {
        out,
        size,
        samples,
        geometry,
        precision,
        emit,
    } = args;
    iblbake::limits::check_lut(size, samples, ("--size", "--samples"))
        .map_err(|e| format!("invalid option: {e}"))?;
    let lut = match samples {
        None => iblbake::products::lut::bake_quadrature(size, size, geometry),
        Some(n) => iblbake::products::lut::bake(size, size, n, geometry),
    };
    let bytes = if let Some(lang) = emit {
        iblbake::encode::code::lut(&lut, samples, geometry, lang).into_bytes()
    } else if out.extension().is_some_and(|e| e == "exr") {
        iblbake::encode::exr::encode_rg(size, size, &lut.data, &out).map_err(|e| e.to_string())?
    } else {
        output::lut_ktx2(&lut, precision)
            .map_err(|e| e.to_string())?
            .0
    };
    write_file(&out, &bytes)?;
    let method = samples.map_or("quadrature".to_string(), |n| format!("{n} samples"));
    println!(
        "wrote {} ({size}x{size}, {method}, {})",
        out.display(),
        geometry.name()
    );
    Ok(())
}
