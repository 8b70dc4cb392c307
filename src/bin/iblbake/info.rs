//! `iblbake info`: Describe KTX2, KTX1 or EXR files.

use std::path::PathBuf;

/// The arguments of `iblbake info`.
#[derive(clap::Args)]
pub struct InfoArgs {
    /// The files.
    #[arg(required = true)]
    pub files: Vec<PathBuf>,
}

/// Runs `iblbake info`.
pub fn run(args: InfoArgs) -> Result<(), String> {
    let InfoArgs { files } = args;
    // Every file is described; the first failure is reported after the others.
    let mut first_error = None;
    for file in &files {
        match iblbake::info::describe(file) {
            Ok(s) => print!("{s}"),
            Err(e) if files.len() == 1 => return Err(e.to_string()),
            Err(e) => {
                eprintln!("iblbake: {e}");
                first_error = Some(e);
            }
        }
    }
    match first_error {
        Some(_) => Err("some of the files could not be described (see above)".into()),
        None => Ok(()),
    }
}
