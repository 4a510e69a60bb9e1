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
