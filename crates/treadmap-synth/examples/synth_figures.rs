//! The truth figures of every scenario of a tyre, as a table (the numbers quoted in
//! BENCHMARKS.md and the synth notes):
//!
//! ```sh
//! cargo run --release -p treadmap-synth --example synth_figures -- agri
//! cargo run --release -p treadmap-synth --example synth_figures -- suv coarse
//! ```

use std::time::Instant;
use treadmap_synth::generate::{SynthOptions, generate_case};
use treadmap_synth::scenario::Scenario;
use treadmap_synth::{TyreModel, TyreSpec};

const SCENARIOS: &str =
    "none,plate:10,plate:20,plate:30,plate:40,point:20,long-cleat:30,long-cleat:30:60,lat-cleat:30";

fn main() {
    let mut args = std::env::args().skip(1);
    let tyre = args.next().unwrap_or_else(|| "agri".into());
    let coarse = args.next().is_some_and(|a| a == "coarse");
    let Some(spec) = TyreSpec::by_name(&tyre) else {
        eprintln!("error: unknown tyre `{tyre}` (agri or suv)");
        std::process::exit(2);
    };
    let model = TyreModel::new(&spec).expect("built-in tyre");
    let options = if coarse {
        SynthOptions::coarse()
    } else {
        SynthOptions::default()
    };
    println!(
        "| scenario | time s | force N | carcass defl. mm | contact mm² | length × width mm | \
lug compr. max / mean mm | inner strain max % (circ / mer) | arc change centreline / meridian / \
worst tag interval % |"
    );
    println!("|---|---|---|---|---|---|---|---|---|");
    for scenario in Scenario::parse_list(SCENARIOS).expect("scenario list") {
        let start = Instant::now();
        let case = generate_case(&model, &scenario, &options, 1).expect("case generates");
        let t = &case.truth;
        println!(
            "| {} | {:.2} | {:.0} | {:.1} | {:.0} | {:.0} × {:.0} | {:.2} / {:.2} | {:.2} ({:.2} / \
{:.2}) | {:+.2} / {:+.2} / {:+.2} |",
            scenario,
            start.elapsed().as_secs_f64(),
            t.contact_force_n,
            t.carcass_deflection_mm,
            t.contact.net_area_mm2,
            t.contact.length_mm,
            t.contact.width_mm,
            t.lug_compression.max_mm,
            t.lug_compression.mean_contact_mm,
            100.0 * t.inner_strain.max_abs,
            100.0 * t.inner_strain.circumferential_max_abs,
            100.0 * t.inner_strain.meridional_max_abs,
            100.0 * t.inner_arc_length.centreline_change,
            100.0 * t.inner_arc_length.meridian_change,
            100.0 * t.inner_arc_length.worst_tag_interval_change,
        );
    }
}
