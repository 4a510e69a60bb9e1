//! `netlist`: check and compile spiking-controller netlists, and report the
//! chip resources of a netlist or an image.
//!
//! Exit codes: 0 ok, 2 a bad netlist, image or argument.

use std::io::{self, Write};
use std::path::{Path, PathBuf};
use std::process::ExitCode;

use anyhow::{Context, Result};
use clap::{Parser, Subcommand};

use compiler::report::report;
use compiler::{compile_file, discretize::Report};

#[derive(Parser)]
#[command(name = "netlist", version, about = "Compile spiking-controller netlists to chipemu images")]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Parse, discretize and place a netlist; print what it uses and any
    /// parameter the chip cannot hit within 1 %.
    Check {
        /// The netlist (TOML).
        file: PathBuf,
    },
    /// Compile a netlist into a chip image.
    Compile {
        /// The netlist (TOML).
        file: PathBuf,
        /// Where to write the image.
        #[arg(short, long, value_name = "IMAGE")]
        out: PathBuf,
    },
    /// Write the shipped controllers (the paper's one joint, Reacher and
    /// Jaco netlists) into a directory, to read, change and compile.
    Shipped {
        /// The directory (created if missing).
        #[arg(short, long, value_name = "DIR")]
        out: PathBuf,
    },
    /// Import a NIR graph (snnTorch, Norse, Sinabs, Rockpool, Lava-DL,
    /// nengo) as a netlist with its weight files, or as an image. Runs the
    /// chipemu Python package's importer (`pip install './python[nir]'`),
    /// with $CHIPEMU_PYTHON or python3.
    Import {
        /// The NIR file (HDF5, as `nir.write` makes).
        model: PathBuf,
        /// NET.toml (weight files are written beside it) or IMAGE.img.
        #[arg(short, long, value_name = "OUT")]
        out: PathBuf,
        /// Timestep in the graph's time unit (seconds for the exporters above).
        #[arg(long, default_value_t = 1e-3)]
        dt: f64,
        /// How the equations are discretised: forward Euler, or exact exponential factors.
        #[arg(long, value_parser = ["euler", "exp"], default_value = "euler")]
        method: String,
    },
    /// Per-core and total resources of a netlist or an image, and every
    /// port, probe and named compartment.
    Report {
        /// A netlist (TOML) or an image (.img).
        file: PathBuf,
        /// One JSON object instead of a table.
        #[arg(long)]
        json: bool,
    },
}

fn main() -> ExitCode {
    chip::cli::exit_code("netlist", run(chip::cli::parse("netlist")))
}

fn print_deviations(r: &Report) {
    for d in &r.deviations {
        eprintln!(
            "netlist: note: {}: {} {} becomes {} on the chip ({:.1} % off)",
            d.element,
            d.parameter,
            d.requested,
            d.achieved,
            d.relative_error * 100.0
        );
    }
}

fn is_image(path: &Path) -> Result<bool> {
    use std::io::Read;
    let mut head = [0u8; 8];
    let n = std::fs::File::open(path)
        .and_then(|mut f| f.read(&mut head))
        .with_context(|| format!("cannot read {}", path.display()))?;
    Ok(head[..n] == chip::image::MAGIC)
}

/// `netlist import`: the Python package's NIR importer, which reads the
/// HDF5 file with the reference `nir` package.
fn import(model: &Path, target: &Path, dt: f64, method: &str) -> Result<()> {
    if !(dt.is_finite() && dt > 0.0) {
        anyhow::bail!("--dt must be a positive number of the graph's time unit, not {dt}");
    }
    let python = std::env::var_os("CHIPEMU_PYTHON").unwrap_or_else(|| "python3".into());
    let check = std::process::Command::new(&python).args(["-c", "import chipemu.nir, nir"]).output();
    match check {
        Err(e) => {
            anyhow::bail!("cannot run {} ({e}); set CHIPEMU_PYTHON to a Python with chipemu", python.to_string_lossy())
        }
        Ok(o) if !o.status.success() => anyhow::bail!(
            "{} cannot import chipemu.nir and nir; install them with `pip install './python[nir]'` in the \
             checkout, or set CHIPEMU_PYTHON to a Python that has them",
            python.to_string_lossy()
        ),
        Ok(_) => {}
    }
    let status = std::process::Command::new(&python)
        .args(["-m", "chipemu.nir"])
        .arg(model)
        .arg("-o")
        .arg(target)
        .args(["--dt", &dt.to_string(), "--method", method])
        .status()
        .with_context(|| format!("running {}", python.to_string_lossy()))?;
    if !status.success() {
        anyhow::bail!("{}: not imported (see above)", model.display());
    }
    Ok(())
}

fn run(cli: Cli) -> Result<()> {
    let mut out = io::stdout().lock();
    match cli.command {
        Command::Check { file } => {
            let c = compile_file(&file)?;
            print_deviations(&c.report);
            let r = report(&c.image);
            writeln!(
                out,
                "{}: ok: {} compartments, {} connections, {} core(s), scale {}",
                file.display(),
                r.compartments,
                r.connections,
                r.cores,
                c.report.scale
            )?;
        }
        Command::Compile { file, out: image } => {
            let c = compile_file(&file)?;
            print_deviations(&c.report);
            c.image.save(&image)?;
        }
        Command::Shipped { out: dir } => {
            for p in compiler::shipped::write_all(&dir).with_context(|| format!("writing into {}", dir.display()))? {
                writeln!(out, "{}", p.display())?;
            }
        }
        Command::Import { model, out: target, dt, method } => import(&model, &target, dt, &method)?,
        Command::Report { file, json } => {
            let image = if is_image(&file)? {
                chip::Image::load_for(&file, &chip::SnipRegistry::builtin())?
            } else {
                let c = compile_file(&file)?;
                print_deviations(&c.report);
                c.image
            };
            let r = report(&image);
            if json {
                writeln!(out, "{}", serde_json::to_string(&r)?)?;
            } else {
                write!(out, "{r}")?;
            }
        }
    }
    Ok(())
}
