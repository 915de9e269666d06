//! `treadmap`: the command-line front end. Arguments are parsed by clap, checked into a
//! validated form before any work starts, and handed to the library crates.

mod commands;
mod inputs;
mod paths;
mod report;

use clap::{Parser, Subcommand};
use std::process::ExitCode;

#[derive(Parser)]
#[command(name = "treadmap", version, about = "Deformed tyre tread from the inside of a loaded tyre", long_about = None)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Describe scans, tag lists and curves: format, counts, bounds, properties, units.
    Info(commands::info::InfoArgs),
    /// Convert a scan between PLY, OBJ, STL and XYZ/CSV (or rescale a tag list).
    Convert(commands::convert::ConvertArgs),
    /// Bake a tread thickness map (.tif + .png preview) from a reference scan and its tags.
    Bake(commands::bake::BakeArgs),
    /// Split a full-tyre mesh into its inner and outer surfaces, using the tags' frame.
    Split(commands::split::SplitArgs),
    /// Estimate the deformed outer tread from a measured inner cloud, its tags and the map.
    Apply(commands::apply::ApplyArgs),
    /// Align an estimate to a measured outside (ICP) and report signed cloud-to-mesh distances.
    Compare(Box<commands::compare::CompareArgs>),
    /// Contact patch of an estimated tread on a flat obstacle: areas, shape, clearance, print.
    Contact(commands::contact::ContactArgs),
    /// The 2D cross-section method: bake a thickness profile, apply it, extract curves.
    Section(commands::section::SectionArgs),
    /// Synthetic tyre, reference scan and loaded cases with exact ground truth.
    Synth(commands::synth::SynthArgs),
    /// The whole method on a synthetic tyre: one table and a self-contained HTML report.
    Demo(commands::demo::DemoArgs),
}

/// A closed pipe (`treadmap info scan.ply | head -1`) ends the program quietly, as it ends
/// `cat`: Rust starts programs with SIGPIPE ignored, and every `println!` of a summary would
/// then panic on the broken pipe. Output files are written atomically, so nothing partial is
/// left (the signal can only arrive at a write to stdout or stderr).
#[cfg(unix)]
fn end_quietly_on_a_closed_pipe() {
    // SAFETY: sets the default disposition of one signal, before any other thread exists.
    unsafe {
        libc::signal(libc::SIGPIPE, libc::SIG_DFL);
    }
}

fn main() -> ExitCode {
    #[cfg(unix)]
    end_quietly_on_a_closed_pipe();
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Info(args) => commands::info::run(args),
        Command::Convert(args) => commands::convert::run(args),
        Command::Bake(args) => commands::bake::run(args),
        Command::Split(args) => commands::split::run(args),
        Command::Apply(args) => commands::apply::run(args),
        Command::Compare(args) => commands::compare::run(*args),
        Command::Contact(args) => commands::contact::run(args),
        Command::Section(args) => commands::section::run(args),
        Command::Synth(args) => commands::synth::run(args),
        Command::Demo(args) => commands::demo::run(args),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            // A scan refused for a NaN vertex gets the way to keep going with it.
            let non_finite = e.chain().any(|cause| {
                cause
                    .downcast_ref::<treadmap_io::ReadError>()
                    .is_some_and(|r| matches!(r.kind, treadmap_io::ReadErrorKind::NonFinite { .. }))
            });
            let hint = if non_finite {
                "; `treadmap convert IN OUT --drop-non-finite` leaves such vertices out"
            } else {
                ""
            };
            eprintln!("error: {e:#}{hint}");
            ExitCode::from(1)
        }
    }
}
