//! The packager: renders each model's `modelDescription.xml` from its variable table,
//! writes the committed copy under `modelDescription/`, and zips the FMU.
//!
//! ```text
//! cargo run --release --bin package -- [--check] [--lib PATH] [--win64-lib PATH] [--out DIR]
//! ```
//!
//! - `--check`: only compare each rendering with the committed file; exit 1 with a summary
//!   of the differences if any differs (nothing is written).
//! - `--lib PATH`: the shared library to package (default
//!   `<target>/release/libcombining_gear.so`; build it with `cargo build --release --lib`).
//! - `--win64-lib PATH`: the same library cross-built for 64-bit Windows
//!   (`<target>/x86_64-pc-windows-gnu/release/combining_gear.dll`; `./scripts/package` builds
//!   and passes it when the cross toolchain of `./scripts/setup-cross` is present); without
//!   it the FMUs hold the Linux binary only.
//! - `--out DIR`: where the `.fmu` files go (default `<target>/fmu`).
//!
//! Each `<Identifier>.fmu` holds exactly `modelDescription.xml`,
//! `binaries/linux64/<Identifier>.so`, with `--win64-lib` also
//! `binaries/win64/<Identifier>.dll`, `documentation/index.html` and
//! `documentation/model.md` (the account of the model, the registry's `document`). The archive is
//! deterministic (fixed timestamps and permissions, fixed order), so packaging the same
//! inputs twice gives identical bytes.
#![forbid(unsafe_code)]

use combining_gear::description::{committed_path, format_real, render, structure_indices};
use combining_gear::models::{by_identifier, MODELS};
use combining_gear::variables::{Bound, ModelInfo, Range, Start, VarType, Variable, UNITS};
use std::error::Error;
use std::fmt::Write as _;
use std::io::Write as _;
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use zip::write::SimpleFileOptions;
use zip::{CompressionMethod, DateTime, ZipWriter};

#[path = "package/fmi3.rs"]
mod fmi3;

type Failure = Box<dyn Error>;

const USAGE: &str = "usage: package [--check] [--lib PATH] [--win64-lib PATH] [--out DIR]

  --check           compare the rendered modelDescription.xml of every model with the
                    committed file and exit 1 if any differs; write nothing
  --lib PATH        shared library to package as binaries/linux64 (default
                    <target>/release/libcombining_gear.so)
  --win64-lib PATH  the library built for x86_64-pc-windows-gnu, packaged as
                    binaries/win64 (default: none, the FMUs hold linux64 only)
  --out DIR         directory for the .fmu files (default <target>/fmu)";

/// Command-line options.
struct Options {
    check: bool,
    lib: PathBuf,
    win64_lib: Option<PathBuf>,
    out: PathBuf,
}

/// The repository root (where `Cargo.toml` is).
fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// Cargo's target directory: `$CARGO_TARGET_DIR` if set, else `<root>/target`.
fn target_dir() -> PathBuf {
    match std::env::var_os("CARGO_TARGET_DIR") {
        Some(dir) => {
            let dir = PathBuf::from(dir);
            if dir.is_absolute() {
                dir
            } else {
                root().join(dir)
            }
        }
        None => root().join("target"),
    }
}

fn parse_args() -> Result<Option<Options>, Failure> {
    let mut options = Options {
        check: false,
        lib: target_dir().join("release").join("libcombining_gear.so"),
        win64_lib: None,
        out: target_dir().join("fmu"),
    };
    let mut args = std::env::args_os().skip(1);
    while let Some(arg) = args.next() {
        let mut value = |flag: &str| {
            args.next()
                .map(PathBuf::from)
                .ok_or_else(|| format!("{flag} needs a value\n{USAGE}"))
        };
        match arg.to_str() {
            Some("--check") => options.check = true,
            Some("--lib") => options.lib = value("--lib")?,
            Some("--win64-lib") => options.win64_lib = Some(value("--win64-lib")?),
            Some("--out") => options.out = value("--out")?,
            Some("-h" | "--help") => {
                println!("{USAGE}");
                return Ok(None);
            }
            _ => return Err(format!("unknown argument {arg:?}\n{USAGE}").into()),
        }
    }
    Ok(Some(options))
}

fn main() -> ExitCode {
    let result = parse_args().and_then(|options| match options {
        None => Ok(true),
        Some(options) if options.check => Ok(check()? & fmi3::check()?),
        Some(options) => package(&options).map(|()| true),
    });
    match result {
        Ok(true) => ExitCode::SUCCESS,
        Ok(false) => ExitCode::FAILURE,
        Err(e) => {
            eprintln!("package: {e}");
            ExitCode::FAILURE
        }
    }
}

/// `--check`: whether every committed description equals its rendering.
fn check() -> Result<bool, Failure> {
    let mut clean = true;
    for info in MODELS.iter().map(|m| m.info) {
        let rendered = render(info)?;
        let relative = committed_path(info);
        let path = root().join(&relative);
        match std::fs::read_to_string(&path) {
            Ok(committed) if committed == rendered => println!("{relative}: up to date"),
            Ok(committed) => {
                clean = false;
                eprintln!("{relative}: differs from the rendering of the variable table");
                eprint!("{}", diff_summary(&committed, &rendered));
            }
            Err(e) => {
                clean = false;
                eprintln!("{relative}: cannot be read ({e})");
            }
        }
    }
    if !clean {
        eprintln!("run ./scripts/package to regenerate, and commit the result");
    }
    Ok(clean)
}

/// A short account of how `committed` differs from `rendered`: the number of differing
/// lines and the first few of them.
fn diff_summary(committed: &str, rendered: &str) -> String {
    const SHOWN: usize = 5;
    let old: Vec<&str> = committed.lines().collect();
    let new: Vec<&str> = rendered.lines().collect();
    let n = old.len().max(new.len());
    let differing: Vec<usize> = (0..n).filter(|&i| old.get(i) != new.get(i)).collect();
    let mut out = format!(
        "  {} of {} lines differ (committed {} lines, rendered {})\n",
        differing.len(),
        n,
        old.len(),
        new.len()
    );
    for &i in differing.iter().take(SHOWN) {
        let _ = writeln!(out, "  line {}:", i + 1);
        let _ = writeln!(out, "    - {}", old.get(i).copied().unwrap_or("(none)"));
        let _ = writeln!(out, "    + {}", new.get(i).copied().unwrap_or("(none)"));
    }
    if differing.len() > SHOWN {
        let _ = writeln!(out, "  ... and {} more", differing.len() - SHOWN);
    }
    if differing.is_empty() {
        // Same lines, different bytes: line endings or the final newline.
        out.push_str("  the lines agree; line endings or the final newline differ\n");
    }
    out
}

/// Writes the committed descriptions and the FMUs.
fn package(options: &Options) -> Result<(), Failure> {
    let library = std::fs::read(&options.lib).map_err(|e| {
        format!(
            "cannot read the library {} ({e}); build it with `cargo build --release --lib` \
             or pass --lib PATH",
            options.lib.display()
        )
    })?;
    let mut binaries = vec![Binary {
        platform: "linux64",
        extension: "so",
        bytes: library,
    }];
    if let Some(path) = &options.win64_lib {
        let bytes = std::fs::read(path).map_err(|e| {
            format!(
                "cannot read the Windows library {} ({e}); build it with `cargo build \
                 --release --lib --target x86_64-pc-windows-gnu`",
                path.display()
            )
        })?;
        binaries.push(Binary {
            platform: "win64",
            extension: "dll",
            bytes,
        });
    }
    std::fs::create_dir_all(&options.out)
        .map_err(|e| format!("cannot create {} ({e})", options.out.display()))?;
    for info in MODELS.iter().map(|m| m.info) {
        let xml = render(info)?;
        let relative = committed_path(info);
        let path = root().join(&relative);
        write_if_changed(&path, xml.as_bytes())?;
        println!("{}", path.display());

        let html = documentation(info, &binaries);
        let fmu = zip_fmu(info, &xml, &binaries, &html)?;
        let fmu_path = options.out.join(format!("{}.fmu", info.identifier));
        write_if_changed(&fmu_path, &fmu)?;
        println!("{}", fmu_path.display());
    }
    fmi3::package(options, &binaries)
}

/// Writes `bytes` to `path` unless it already holds exactly them (so file times stay put).
fn write_if_changed(path: &Path, bytes: &[u8]) -> Result<(), Failure> {
    if std::fs::read(path).is_ok_and(|old| old == bytes) {
        return Ok(());
    }
    if let Some(dir) = path.parent() {
        std::fs::create_dir_all(dir)
            .map_err(|e| format!("cannot create {} ({e})", dir.display()))?;
    }
    std::fs::write(path, bytes).map_err(|e| format!("cannot write {} ({e})", path.display()))?;
    Ok(())
}

/// One platform's build of the library, as packaged under `binaries/<platform>/`.
struct Binary {
    /// The FMI platform folder name (`linux64`, `win64`).
    platform: &'static str,
    /// The shared library's file extension on that platform, without the dot.
    extension: &'static str,
    bytes: Vec<u8>,
}

impl Binary {
    /// The path of the binary inside the FMU of model `identifier`.
    fn entry(&self, identifier: &str) -> String {
        format!("binaries/{}/{identifier}.{}", self.platform, self.extension)
    }
}

/// The `.fmu` archive of one model, byte-for-byte reproducible.
fn zip_fmu(
    info: &ModelInfo,
    xml: &str,
    binaries: &[Binary],
    html: &str,
) -> Result<Vec<u8>, Failure> {
    let options = SimpleFileOptions::default()
        .compression_method(CompressionMethod::Deflated)
        .compression_level(Some(9))
        .last_modified_time(DateTime::default())
        .unix_permissions(0o644);
    let mut entries: Vec<(String, &[u8])> =
        vec![("modelDescription.xml".to_owned(), xml.as_bytes())];
    for binary in binaries {
        entries.push((binary.entry(info.identifier), &binary.bytes));
    }
    entries.push(("documentation/index.html".to_owned(), html.as_bytes()));
    let document = by_identifier(info.identifier).map_or("", |m| m.document);
    entries.push(("documentation/model.md".to_owned(), document.as_bytes()));
    let mut zip = ZipWriter::new(std::io::Cursor::new(Vec::new()));
    for (name, bytes) in entries {
        let permissions = if name.starts_with("binaries/") {
            0o755
        } else {
            0o644
        };
        zip.start_file(name.as_str(), options.unix_permissions(permissions))?;
        zip.write_all(bytes)?;
    }
    Ok(zip.finish()?.into_inner())
}

/// Escapes text for HTML element content and double-quoted attributes.
fn esc(text: &str) -> String {
    let mut out = String::with_capacity(text.len());
    for c in text.chars() {
        match c {
            '&' => out.push_str("&amp;"),
            '<' => out.push_str("&lt;"),
            '>' => out.push_str("&gt;"),
            '"' => out.push_str("&quot;"),
            c => out.push(c),
        }
    }
    out
}

/// A real for the documentation, as in the XML.
fn num(x: f64) -> String {
    format_real(x).unwrap_or_else(|| x.to_string())
}

fn start_text(v: &Variable) -> String {
    match v.start {
        Start::None => "—".to_owned(),
        Start::Real(x) => num(x),
        Start::Integer(i) => i.to_string(),
        Start::Boolean(b) => b.to_string(),
    }
}

fn range_text(v: &Variable) -> String {
    if v.ty == VarType::Boolean || v.range == Range::ANY {
        return "—".to_owned();
    }
    let int = v.ty == VarType::Integer;
    let show = |x: f64| if int { format!("{x}") } else { num(x) };
    let lo = match v.range.min {
        Bound::None => "(−∞".to_owned(),
        Bound::Inclusive(x) => format!("[{}", show(x)),
        Bound::Exclusive(x) => format!("({}", show(x)),
    };
    let hi = match v.range.max {
        Bound::None => "∞)".to_owned(),
        Bound::Inclusive(x) => format!("{}]", show(x)),
        Bound::Exclusive(x) => format!("{})", show(x)),
    };
    format!("{lo}, {hi}")
}

fn unit_text(v: &Variable) -> String {
    match (v.unit, v.display_unit) {
        (Some(u), Some(d)) => format!("{} (shown in {})", esc(u), esc(d)),
        (Some(u), None) => esc(u),
        (None, _) => "—".to_owned(),
    }
}

fn causality_text(v: &Variable) -> &'static str {
    use combining_gear::variables::Causality::*;
    match v.causality {
        Parameter => "parameter",
        CalculatedParameter => "calculatedParameter",
        Input => "input",
        Output => "output",
    }
}

fn variability_text(v: &Variable) -> &'static str {
    use combining_gear::variables::Variability::*;
    match v.variability {
        Fixed => "fixed",
        Tunable => "tunable",
        Continuous => "continuous",
        Discrete => "discrete",
    }
}

fn type_text(v: &Variable) -> &'static str {
    match v.ty {
        VarType::Real => "Real",
        VarType::Integer => "Integer",
        VarType::Boolean => "Boolean",
    }
}

const STYLE: &str = "body{font-family:system-ui,sans-serif;max-width:72rem;margin:2rem auto;\
padding:0 1rem;line-height:1.45;color:#222}table{border-collapse:collapse;margin:1rem 0}\
th,td{border:1px solid #ccc;padding:.25rem .5rem;text-align:left;vertical-align:top}\
th{background:#f2f2f2}td.n{font-family:ui-monospace,monospace;white-space:nowrap}\
code,.eq{font-family:ui-monospace,monospace}.eq{display:block;margin:.4rem 0 .4rem 1.5rem;\
white-space:pre-wrap}h2{margin-top:2rem;border-bottom:1px solid #ddd}";

/// The Model Exchange section of the documentation: the state vector and the event
/// indicators, from the table.
fn model_exchange_section(h: &mut String, info: &ModelInfo) {
    if info.states().next().is_none() {
        h.push_str(
            "<h2 id=\"model-exchange\">Model Exchange</h2>\n<p>Instantiated with \
             <code>fmi2ModelExchange</code>: no continuous states and no event indicators. \
             The outputs are functions of the inputs and parameters, evaluated at what the \
             importer last set (the same functions as in Co-Simulation); \
             <code>fmi2GetDirectionalDerivative</code> is not provided (there are no state \
             derivatives).</p>\n",
        );
        return;
    }
    let _ = write!(
        h,
        "<h2 id=\"model-exchange\">Model Exchange</h2>\n<p>Instantiated with \
         <code>fmi2ModelExchange</code>, the importer's solver integrates the continuous states \
         below (in the order of <code>fmi2GetContinuousStates</code>) and locates the event \
         indicators' zeros, the backlash boundaries. The Lyapunov and energy companions, the \
         Poincar&eacute; recorder and ensembles need the FMU's own stepper and are refused in \
         Model Exchange; the step settings have no effect there.</p>\n<table>\n\
         <tr><th>#</th><th>state</th><th>derivative</th><th>unit of the state</th></tr>\n"
    );
    for (k, (state, der)) in info.states().enumerate() {
        let _ = writeln!(
            h,
            "<tr><td>{k}</td><td class=\"n\">{}</td><td class=\"n\">{}</td><td>{}</td></tr>",
            esc(state.name),
            esc(der.name),
            unit_text(state),
        );
    }
    h.push_str("</table>\n<table>\n<tr><th>#</th><th>event indicator</th></tr>\n");
    for (k, e) in info.event_indicators.iter().enumerate() {
        let _ = writeln!(h, "<tr><td>{k}</td><td>{}</td></tr>", esc(e));
    }
    h.push_str("</table>\n");
}

/// The self-contained `documentation/index.html` of one model: what it is, the equations
/// in brief (where written for the model), the variables and the units.
fn documentation(info: &ModelInfo, binaries: &[Binary]) -> String {
    let (start, stop, step) = info.default_experiment;
    let platforms: Vec<String> = binaries
        .iter()
        .map(|b| format!("<code>{}</code>", esc(&b.entry(info.identifier))))
        .collect();
    let mut h = String::new();
    let _ = write!(
        h,
        "<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n\
         <title>{id} — FMI 2.0 {interfaces} FMU</title>\n<style>{STYLE}</style>\n</head>\n<body>\n\
         <h1>{id}</h1>\n<p>{desc}.</p>\n<table>\n\
         <tr><th>Standard</th><td>FMI 2.0, {interfaces}, {binary} {platforms}</td></tr>\n\
         <tr><th>GUID</th><td><code>{guid}</code></td></tr>\n\
         <tr><th>Default experiment</th><td>start {start} s, stop {stop} s, communication step {step} s</td></tr>\n\
         <tr><th>Variables</th><td>{n} (see <a href=\"#variables\">the table</a>)</td></tr>\n\
         </table>\n",
        id = esc(info.identifier),
        binary = if binaries.len() == 1 { "binary" } else { "binaries" },
        platforms = platforms.join(", "),
        desc = esc(info.description.trim_end_matches('.')),
        guid = esc(&info.guid()),
        start = num(start),
        stop = num(stop),
        step = num(step),
        n = info.variables.len(),
        interfaces = if info.provides_model_exchange() {
            "Co-Simulation and Model Exchange"
        } else {
            "Co-Simulation"
        },
    );
    h.push_str(
        "<p>The account of the model, its equations, parameters, ports and numerical method: \
         <a href=\"model.md\"><code>model.md</code></a> in this folder.</p>\n",
    );
    if let Some(equations) = by_identifier(info.identifier).and_then(|m| m.equations) {
        h.push_str(equations);
    }

    if info.provides_model_exchange() {
        model_exchange_section(&mut h, info);
    }

    let (outputs, initial_unknowns) = structure_indices(info.variables);
    let _ = write!(
        h,
        "<h2 id=\"variables\">Variables</h2>\n<p>In ModelVariables order; the value reference \
         (vr) is what <code>fmi2Get*</code>/<code>fmi2Set*</code> take. Ranges are enforced by the \
         setters: a value outside is refused with <code>fmi2Error</code> and a log message. \
         {no} outputs, {ni} initial unknowns.</p>\n<table>\n<tr><th>name</th><th>vr</th>\
         <th>causality</th><th>variability</th><th>type</th><th>start</th><th>unit</th>\
         <th>range</th><th>description</th></tr>\n",
        no = outputs.len(),
        ni = initial_unknowns.len(),
    );
    for v in info.variables {
        let _ = writeln!(
            h,
            "<tr><td class=\"n\">{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td>\
             <td class=\"n\">{}</td><td>{}</td><td class=\"n\">{}</td><td>{}</td></tr>",
            esc(v.name),
            v.vr,
            causality_text(v),
            variability_text(v),
            type_text(v),
            esc(&start_text(v)),
            unit_text(v),
            esc(&range_text(v)),
            esc(v.description),
        );
    }
    h.push_str("</table>\n");

    h.push_str(
        "<h2>Units</h2>\n<table>\n<tr><th>unit</th><th>in SI base units</th>\
         <th>display unit</th></tr>\n",
    );
    for u in UNITS
        .iter()
        .filter(|u| info.variables.iter().any(|v| v.unit == Some(u.name)))
    {
        let base: Vec<String> = [("kg", u.kg), ("m", u.m), ("s", u.s), ("rad", u.rad)]
            .iter()
            .filter(|(_, e)| *e != 0)
            .map(|(b, e)| {
                if *e == 1 {
                    (*b).to_owned()
                } else {
                    format!("{b}<sup>{e}</sup>")
                }
            })
            .collect();
        let display = match u.display {
            Some((d, factor)) => format!("{} = {} · {}", esc(d), num(factor), esc(u.name)),
            None => "—".to_owned(),
        };
        let _ = writeln!(
            h,
            "<tr><td class=\"n\">{}</td><td>{}</td><td>{}</td></tr>",
            esc(u.name),
            base.join("·"),
            display
        );
    }
    h.push_str("</table>\n</body>\n</html>\n");
    h
}
