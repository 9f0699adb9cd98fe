//! `marths package`: the three FMUs, the two systems (SSP and container descriptions) and,
//! optionally, the model descriptions.

use crate::ops::package;
use anyhow::Result;
use std::path::PathBuf;

/// The arguments of `marths package`.
#[derive(clap::Args)]
#[command(after_help = include_str!("help/package.txt").trim_end())]
pub struct PackageArgs {
    /// Folder of the built shared libraries (lib<modelIdentifier>.so).
    #[arg(long, default_value = "target/release")]
    lib_dir: PathBuf,
    /// Folder of the win64 DLLs (<modelIdentifier>.dll), as scripts/win64/build.sh writes them;
    /// when it has none, the FMUs are linux64 only.
    #[arg(
        long,
        value_name = "DIR",
        default_value = "target/x86_64-pc-windows-gnu/release"
    )]
    win64_dir: PathBuf,
    /// Package the linux64 binaries only, even when --win64-dir has DLLs.
    #[arg(long)]
    no_win64: bool,
    /// Output folder for the .fmu files.
    #[arg(long, default_value = "dist")]
    out: PathBuf,
    /// Also write the generated model descriptions into this folder (the checked-in copies).
    #[arg(long, value_name = "DIR")]
    model_descriptions: Option<PathBuf>,
}

/// `marths package`.
pub fn main(args: PackageArgs) -> Result<()> {
    let repo = std::env::current_dir()?;
    let dirs = package::BinaryDirs {
        linux64: args.lib_dir.clone(),
        win64: (!args.no_win64).then(|| args.win64_dir.clone()),
    };
    let mut with_win64 = true;
    for id in package::FMUS {
        let (path, platforms) = package::package_fmu(id, &dirs, &repo, &args.out)?;
        println!("{} ({})", path.display(), platforms.join(", "));
        with_win64 &= platforms.contains(&"win64");
    }
    if args.no_win64 {
        eprintln!("note: the FMUs are linux64 only (--no-win64)");
    } else if !with_win64 {
        eprintln!(
            "note: the FMUs are linux64 only: no win64 DLLs in {} (build them with `bash scripts/win64/build.sh`)",
            args.win64_dir.display()
        );
    }
    for p in package::write_systems(&args.out)? {
        println!("{}", p.display());
    }
    if let Some(dir) = args.model_descriptions {
        for p in package::write_model_descriptions(&dir)? {
            println!("{}", p.display());
        }
    }
    Ok(())
}
