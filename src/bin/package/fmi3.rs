//! The FMI 3.0 FMUs: the same library and variable table as the FMI 2.0 ones, with the
//! FMI 3.0 `modelDescription.xml` of [`combining_gear::description::fmi3`], written to
//! `<out>/fmi3/<Identifier>.fmu` with the binaries under the FMI 3.0 platform names
//! (`binaries/x86_64-linux/<Identifier>.so`, `binaries/x86_64-windows/<Identifier>.dll`).

use super::{esc, root, write_if_changed, zip_fmu, Binary, Failure, Options};
use combining_gear::description::fmi3::{committed_path, render};
use combining_gear::fmi3::layout::{Layout, Role};
use combining_gear::fmi3::names::fmi3_wording;
use combining_gear::models::{by_identifier, MODELS};
use combining_gear::variables::ModelInfo;
use std::fmt::Write as _;

/// The FMI 3.0 platform folder of an FMI 2.0 one.
fn platform(fmi2: &str) -> &'static str {
    match fmi2 {
        "win64" => "x86_64-windows",
        _ => "x86_64-linux",
    }
}

/// `--check`: whether every committed FMI 3.0 description equals its rendering.
pub fn check() -> Result<bool, Failure> {
    let mut clean = true;
    for info in MODELS.iter().map(|m| m.info) {
        let rendered = render(info)?;
        let relative = committed_path(info);
        match std::fs::read_to_string(root().join(&relative)) {
            Ok(committed) if committed == rendered => println!("{relative}: up to date"),
            Ok(committed) => {
                clean = false;
                eprintln!("{relative}: differs from the rendering of the variable table");
                eprint!("{}", super::diff_summary(&committed, &rendered));
            }
            Err(e) => {
                clean = false;
                eprintln!("{relative}: cannot be read ({e})");
            }
        }
    }
    Ok(clean)
}

/// Writes the committed FMI 3.0 descriptions and the FMI 3.0 FMUs.
pub fn package(options: &Options, binaries: &[Binary]) -> Result<(), Failure> {
    let binaries: Vec<Binary> = binaries
        .iter()
        .map(|b| Binary {
            platform: platform(b.platform),
            extension: b.extension,
            bytes: b.bytes.clone(),
        })
        .collect();
    let out = options.out.join("fmi3");
    std::fs::create_dir_all(&out).map_err(|e| format!("cannot create {} ({e})", out.display()))?;
    for info in MODELS.iter().map(|m| m.info) {
        let xml = render(info)?;
        let path = root().join(committed_path(info));
        write_if_changed(&path, xml.as_bytes())?;
        println!("{}", path.display());
        let html = documentation(info, &binaries);
        let fmu = zip_fmu(info, &xml, &binaries, &html)?;
        let fmu_path = out.join(format!("{}.fmu", info.identifier));
        write_if_changed(&fmu_path, &fmu)?;
        println!("{}", fmu_path.display());
    }
    Ok(())
}

/// The `documentation/index.html` of an FMI 3.0 FMU: what it is, the equations in brief
/// (where written for the model), and the FMI 3.0 variables with their dimensions.
fn documentation(info: &ModelInfo, binaries: &[Binary]) -> String {
    let layout = Layout::of(info);
    let platforms: Vec<String> = binaries
        .iter()
        .map(|b| format!("<code>{}</code>", esc(&b.entry(info.identifier))))
        .collect();
    let interfaces = if info.provides_model_exchange() {
        "Co-Simulation and Model Exchange"
    } else {
        "Co-Simulation"
    };
    let mut h = String::new();
    let _ = write!(
        h,
        "<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n\
         <title>{id} — FMI 3.0 {interfaces} FMU</title>\n<style>{style}</style>\n</head>\n<body>\n\
         <h1>{id}</h1>\n<p>{desc}.</p>\n<table>\n\
         <tr><th>Standard</th><td>FMI 3.0, {interfaces}, {platforms}</td></tr>\n\
         <tr><th>Instantiation token</th><td><code>{guid}</code> (the GUID of the FMI 2.0 FMU: the same model and binary)</td></tr>\n\
         <tr><th>Variables</th><td>{n} (see <a href=\"#variables\">the table</a>; each family of numbered FMI 2.0 variables is one array)</td></tr>\n\
         </table>\n<p>The model, its equations, parameters, conventions and numerical method: \
         <a href=\"model.md\"><code>model.md</code></a> in this folder.</p>\n",
        id = esc(info.identifier),
        style = super::STYLE,
        desc = esc(info.description.trim_end_matches('.')),
        platforms = platforms.join(", "),
        guid = esc(&info.guid()),
        n = layout.variables.len(),
    );
    if let Some(equations) = by_identifier(info.identifier).and_then(|m| m.equations) {
        h.push_str(equations);
    }
    h.push_str(
        "<h2 id=\"variables\">Variables</h2>\n<p>In ModelVariables order. An array's values move \
         in row-major order in one <code>fmi3GetFloat64</code>/<code>fmi3SetFloat64</code> \
         (<code>nValues</code> counts the elements).</p>\n<table>\n<tr><th>name</th><th>vr</th>\
         <th>causality</th><th>variability</th><th>type</th><th>dimensions</th><th>unit</th>\
         <th>description</th></tr>\n",
    );
    for v in &layout.variables {
        let dims: Vec<String> = v.dims.iter().map(usize::to_string).collect();
        let causality = Layout::causality(v);
        let variability = match v.role {
            Role::Table { .. } => format!("{:?}", v.row.variability).to_lowercase(),
            _ => "continuous".to_owned(),
        };
        let _ = writeln!(
            h,
            "<tr><td class=\"n\">{}</td><td>{}</td><td>{causality}</td><td>{variability}</td>\
             <td>{}</td><td>{}</td><td>{}</td><td>{}</td></tr>",
            esc(&v.name),
            v.vr,
            v.type_name(),
            if dims.is_empty() {
                "—".to_owned()
            } else {
                dims.join(" × ")
            },
            v.row.unit.map_or("—".to_owned(), esc),
            esc(&fmi3_wording(v.row.description)),
        );
    }
    h.push_str("</table>\n</body>\n</html>\n");
    h
}
