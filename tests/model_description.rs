//! The committed `modelDescription.xml` is the rendering of the variable table, and that
//! rendering says what the table says: names, value references, causalities, the
//! ModelStructure indices, units and the GUID, read back with an XML parser independent of
//! the serialiser that wrote it.

use combining_gear::description::{committed_path, render};
use combining_gear::gear::{GEAR_INFO, GEAR_VARIABLES};
use combining_gear::instance::models;
use combining_gear::variables::{Causality, Initial, ModelInfo, Start, Variable};
use quick_xml::events::{BytesStart, Event};
use quick_xml::Reader;
use std::collections::{BTreeMap, BTreeSet, HashMap};
use std::path::Path;

/// One ScalarVariable: its attributes, and the name and attributes of its type element.
#[derive(Debug, Default)]
struct ParsedVariable {
    attrs: HashMap<String, String>,
    ty: String,
    typed: HashMap<String, String>,
}

/// What the parser collects from a modelDescription.xml.
#[derive(Debug, Default)]
struct Parsed {
    root: HashMap<String, String>,
    co_simulation: HashMap<String, String>,
    default_experiment: HashMap<String, String>,
    /// Declared unit names.
    units: BTreeSet<String>,
    /// Display units declared per unit.
    display_units: BTreeMap<String, BTreeSet<String>>,
    log_categories: Vec<String>,
    variables: Vec<ParsedVariable>,
    outputs: Vec<usize>,
    initial_unknowns: Vec<usize>,
}

fn attributes(e: &BytesStart) -> HashMap<String, String> {
    e.attributes()
        .map(|a| {
            let a = a.expect("well-formed attribute");
            (
                String::from_utf8(a.key.as_ref().to_vec()).expect("UTF-8 name"),
                a.unescape_value().expect("unescapable value").into_owned(),
            )
        })
        .collect()
}

fn parse(xml: &str) -> Parsed {
    let mut reader = Reader::from_str(xml);
    let mut parsed = Parsed::default();
    let mut path: Vec<String> = Vec::new();
    let mut unit = String::new();
    loop {
        let event = reader.read_event().expect("well-formed XML");
        let (e, empty) = match &event {
            Event::Start(e) => (e, false),
            Event::Empty(e) => (e, true),
            Event::End(_) => {
                path.pop();
                continue;
            }
            Event::Eof => break,
            _ => continue,
        };
        let name = String::from_utf8(e.name().as_ref().to_vec()).expect("UTF-8 tag");
        let attrs = attributes(e);
        let parent = path.last().map(String::as_str).unwrap_or("");
        match (parent, name.as_str()) {
            ("", "fmiModelDescription") => parsed.root = attrs,
            ("fmiModelDescription", "CoSimulation") => parsed.co_simulation = attrs,
            ("fmiModelDescription", "DefaultExperiment") => parsed.default_experiment = attrs,
            ("UnitDefinitions", "Unit") => {
                unit = attrs["name"].clone();
                parsed.units.insert(unit.clone());
            }
            ("Unit", "DisplayUnit") => {
                parsed
                    .display_units
                    .entry(unit.clone())
                    .or_default()
                    .insert(attrs["name"].clone());
            }
            ("LogCategories", "Category") => parsed.log_categories.push(attrs["name"].clone()),
            ("ModelVariables", "ScalarVariable") => parsed.variables.push(ParsedVariable {
                attrs,
                ..ParsedVariable::default()
            }),
            ("ScalarVariable", ty) => {
                let last = parsed
                    .variables
                    .last_mut()
                    .expect("inside a ScalarVariable");
                last.ty = ty.to_owned();
                last.typed = attrs;
            }
            ("Outputs" | "InitialUnknowns", "Unknown") => {
                assert!(
                    !attrs.contains_key("dependencies"),
                    "no dependencies are declared"
                );
                let index = attrs["index"].parse().expect("integer index");
                if parent == "Outputs" {
                    parsed.outputs.push(index);
                } else {
                    parsed.initial_unknowns.push(index);
                }
            }
            _ => {}
        }
        if !empty {
            path.push(name);
        }
    }
    assert!(path.is_empty(), "every element is closed");
    parsed
}

fn causality_name(c: Causality) -> &'static str {
    match c {
        Causality::Parameter => "parameter",
        Causality::CalculatedParameter => "calculatedParameter",
        Causality::Input => "input",
        Causality::Output => "output",
    }
}

#[test]
fn committed_file_equals_the_rendering() {
    for info in models() {
        let relative = committed_path(info);
        let path = Path::new(env!("CARGO_MANIFEST_DIR")).join(&relative);
        let committed = std::fs::read_to_string(&path).unwrap_or_else(|e| {
            panic!("{relative} cannot be read ({e}); run ./scripts/package to generate it")
        });
        let rendered = render(info).expect("the table renders");
        assert!(
            committed == rendered,
            "{relative} differs from the rendering of the {} variable table; \
             run ./scripts/package to regenerate it and commit the result",
            info.identifier
        );
    }
    assert_eq!(
        committed_path(&GEAR_INFO),
        "modelDescription/modelDescription.xml"
    );
}

#[test]
fn rendering_reads_back_as_the_table() {
    let xml = render(&GEAR_INFO).expect("the table renders");
    let parsed = parse(&xml);

    assert_eq!(parsed.root["fmiVersion"], "2.0");
    assert_eq!(parsed.root["modelName"], GEAR_INFO.identifier);
    assert_eq!(parsed.root["guid"], GEAR_INFO.guid());
    assert_eq!(parsed.root["description"], GEAR_INFO.description);
    assert_eq!(parsed.root["variableNamingConvention"], "flat");
    // The four backlash boundaries delta13 -+ b, delta23 -+ b (Model Exchange).
    assert_eq!(parsed.root["numberOfEventIndicators"], "4");
    assert!(!parsed.root.contains_key("generationDateAndTime"));

    let cs = &parsed.co_simulation;
    assert_eq!(cs["modelIdentifier"], GEAR_INFO.identifier);
    for (flag, value) in [
        ("canHandleVariableCommunicationStepSize", "true"),
        ("canGetAndSetFMUstate", "true"),
        ("canSerializeFMUstate", "true"),
        ("canNotUseMemoryManagementFunctions", "true"),
        ("canBeInstantiatedOnlyOncePerProcess", "false"),
        ("needsExecutionTool", "false"),
        ("canInterpolateInputs", "false"),
        ("maxOutputDerivativeOrder", "0"),
        ("canRunAsynchronuously", "false"),
        ("providesDirectionalDerivative", "false"),
    ] {
        assert_eq!(cs[flag], value, "{flag}");
    }

    let (start, stop, step) = GEAR_INFO.default_experiment;
    let de = &parsed.default_experiment;
    assert_eq!(de["startTime"].parse::<f64>().unwrap(), start);
    assert_eq!(de["stopTime"].parse::<f64>().unwrap(), stop);
    assert_eq!(de["stepSize"].parse::<f64>().unwrap(), step);

    assert_eq!(
        parsed.log_categories,
        ["logStatusError", "logStatusWarning", "logEvents", "logAll"]
    );

    // Every ScalarVariable is its table row, in table order.
    assert_eq!(parsed.variables.len(), GEAR_VARIABLES.len());
    for (pv, v) in parsed.variables.iter().zip(GEAR_VARIABLES) {
        let (attrs, ty, typed) = (&pv.attrs, &pv.ty, &pv.typed);
        assert_eq!(attrs["name"], v.name);
        assert_eq!(attrs["valueReference"], v.vr.to_string(), "{}", v.name);
        assert_eq!(
            attrs["causality"],
            causality_name(v.causality),
            "{}",
            v.name
        );
        assert_eq!(attrs["description"], v.description, "{}", v.name);
        assert_eq!(ty, &format!("{:?}", v.ty), "{}", v.name);
        match v.start {
            Start::None => assert!(!typed.contains_key("start"), "{}", v.name),
            Start::Real(s) => assert_eq!(typed["start"].parse::<f64>().unwrap(), s, "{}", v.name),
            Start::Integer(s) => assert_eq!(typed["start"], s.to_string(), "{}", v.name),
            Start::Boolean(s) => assert_eq!(typed["start"], s.to_string(), "{}", v.name),
        }
        assert_eq!(typed.get("unit").map(String::as_str), v.unit, "{}", v.name);
        assert_eq!(
            typed.get("displayUnit").map(String::as_str),
            v.display_unit,
            "{}",
            v.name
        );
        // A declared range contains the start value.
        if let Some(s) = typed.get("start").and_then(|s| s.parse::<f64>().ok()) {
            if let Some(min) = typed.get("min") {
                assert!(min.parse::<f64>().unwrap() <= s, "{}", v.name);
            }
            if let Some(max) = typed.get("max") {
                assert!(s <= max.parse::<f64>().unwrap(), "{}", v.name);
            }
        }
    }

    // ModelStructure: 1-based indices into ModelVariables.
    let position = |index: usize| &GEAR_VARIABLES[index - 1];
    let expected_outputs: Vec<usize> = (1..=GEAR_VARIABLES.len())
        .filter(|&i| position(i).causality == Causality::Output)
        .collect();
    assert!(!expected_outputs.is_empty());
    assert_eq!(parsed.outputs, expected_outputs);
    for &i in &parsed.outputs {
        let attrs = &parsed.variables[i - 1].attrs;
        assert_eq!(attrs["causality"], "output", "{}", attrs["name"]);
    }
    let initial_unknown = |v: &Variable| match v.causality {
        Causality::Output => v.initial == Some(Initial::Calculated),
        Causality::CalculatedParameter => true,
        _ => false,
    };
    let expected_unknowns: Vec<usize> = (1..=GEAR_VARIABLES.len())
        .filter(|&i| initial_unknown(position(i)))
        .collect();
    assert_eq!(parsed.initial_unknowns, expected_unknowns);
    assert!(parsed.initial_unknowns.windows(2).all(|w| w[0] < w[1]));
    for name in ["F13", "contact13", "w1", "omega_n", "mesh_period", "a5"] {
        let i = GEAR_VARIABLES.iter().position(|v| v.name == name).unwrap() + 1;
        assert!(parsed.initial_unknowns.contains(&i), "{name}");
    }
    for name in ["delta13", "delta23_rate", "omega", "T1"] {
        let i = GEAR_VARIABLES.iter().position(|v| v.name == name).unwrap() + 1;
        assert!(!parsed.initial_unknowns.contains(&i), "{name}");
    }

    // Units: every one used is declared, with its display unit; none is declared unused.
    let used: BTreeSet<String> = parsed
        .variables
        .iter()
        .filter_map(|pv| pv.typed.get("unit").cloned())
        .collect();
    assert_eq!(parsed.units, used);
    for pv in &parsed.variables {
        if let Some(display) = pv.typed.get("displayUnit") {
            let unit = &pv.typed["unit"];
            assert!(
                parsed
                    .display_units
                    .get(unit)
                    .is_some_and(|d| d.contains(display)),
                "display unit {display} of {unit} is declared"
            );
        }
    }
}

/// A copy of `info` over a modified copy of its variables.
fn with_variables(info: &ModelInfo, variables: Vec<Variable>) -> ModelInfo {
    ModelInfo {
        variables: Vec::leak(variables),
        ..*info
    }
}

#[test]
fn guid_changes_exactly_when_the_table_does() {
    let guid = GEAR_INFO.guid();
    assert_eq!(guid, GEAR_INFO.guid());
    assert_eq!(
        guid,
        with_variables(&GEAR_INFO, GEAR_VARIABLES.to_vec()).guid()
    );
    assert_eq!(guid.len(), 38, "{guid}");
    assert!(guid.starts_with('{') && guid.ends_with('}'));

    let mut description = GEAR_VARIABLES.to_vec();
    description[0].description = "changed";
    let mut start = GEAR_VARIABLES.to_vec();
    let b = start.iter_mut().find(|v| v.name == "b").unwrap();
    b.start = Start::Real(0.094);
    let mut fewer = GEAR_VARIABLES.to_vec();
    fewer.pop();
    let mut swapped = GEAR_VARIABLES.to_vec();
    swapped.swap(0, 1);
    let renamed = ModelInfo {
        identifier: "SomethingElse",
        ..GEAR_INFO
    };
    let others = [
        with_variables(&GEAR_INFO, description).guid(),
        with_variables(&GEAR_INFO, start).guid(),
        with_variables(&GEAR_INFO, fewer).guid(),
        with_variables(&GEAR_INFO, swapped).guid(),
        renamed.guid(),
    ];
    for (i, other) in others.iter().enumerate() {
        assert_ne!(other, &guid, "modification {i}");
    }
    let distinct: BTreeSet<&String> = others.iter().collect();
    assert_eq!(distinct.len(), others.len());
}

#[test]
fn a_broken_table_is_refused() {
    let mut duplicate = GEAR_VARIABLES.to_vec();
    duplicate[1].name = duplicate[0].name;
    assert!(render(&with_variables(&GEAR_INFO, duplicate)).is_err());

    let mut unit = GEAR_VARIABLES.to_vec();
    unit[2].unit = Some("furlong");
    assert!(render(&with_variables(&GEAR_INFO, unit)).is_err());

    let mut out_of_range = GEAR_VARIABLES.to_vec();
    let m1 = out_of_range.iter_mut().find(|v| v.name == "m1").unwrap();
    m1.start = Start::Real(-1.0);
    assert!(render(&with_variables(&GEAR_INFO, out_of_range)).is_err());

    let mut wrong_type = GEAR_VARIABLES.to_vec();
    wrong_type[0].start = Start::Real(23.0);
    assert!(render(&with_variables(&GEAR_INFO, wrong_type)).is_err());

    let mut non_finite = GEAR_VARIABLES.to_vec();
    let t1 = non_finite.iter_mut().find(|v| v.name == "T1").unwrap();
    t1.start = Start::Real(f64::NAN);
    assert!(render(&with_variables(&GEAR_INFO, non_finite)).is_err());
}

/// The names a list of the README's variable bullet gives: every word in backticks, with
/// `a1 … a5` standing for a1 to a5.
fn listed_names(segment: &str) -> BTreeSet<String> {
    let mut names = BTreeSet::new();
    for (i, code) in segment.split('`').enumerate() {
        if i % 2 == 0 {
            continue;
        }
        let words: Vec<&str> = code.split_whitespace().collect();
        for (k, w) in words.iter().enumerate() {
            if *w == "…" {
                let (from, to) = (words[k - 1], words[k + 1]);
                let stem = from.trim_end_matches(|c: char| c.is_ascii_digit());
                let a: u32 = from[stem.len()..].parse().expect("numbered first name");
                let b: u32 = to[stem.len()..].parse().expect("numbered last name");
                for n in a..=b {
                    names.insert(format!("{stem}{n}"));
                }
            } else {
                names.insert((*w).to_owned());
            }
        }
    }
    names
}

#[test]
fn readme_variable_lists_are_the_table() {
    let readme = std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("README.md"))
        .expect("README.md");
    let start = readme
        .find("- **Variables**")
        .expect("the Variables bullet");
    let rest = &readme[start + 2..];
    let bullet = &rest[..rest.find("\n- **").expect("the next bullet")];
    // The lists, in the order the bullet gives them; each runs to the next keyword.
    let keywords = [
        "parameters `",
        "inputs `",
        "outputs `",
        "calculated parameters",
        "Tunable between steps:",
    ];
    let mut at: Vec<(usize, &str)> = Vec::new();
    let mut from = 0;
    for k in keywords {
        let i = from
            + bullet[from..]
                .find(k)
                .unwrap_or_else(|| panic!("{k:?} in the bullet"));
        at.push((i, k));
        from = i + k.len();
    }
    let segment = |j: usize| {
        let end = at.get(j + 1).map_or(bullet.len(), |(i, _)| *i);
        listed_names(&bullet[at[j].0..end])
    };
    // The ensemble's arrays are listed by their stem and index letters.
    let listed = |name: &str| -> String {
        if name.starts_with("der(state[") {
            return "der(state[k])".to_owned();
        }
        let Some(i) = name.find('[') else {
            return name.to_owned();
        };
        let stem = &name[..i];
        match stem {
            "member_vr" => "member_vr[j]".to_owned(),
            "member_value" => "member_value[k,j]".to_owned(),
            "monodromy" => "monodromy[i,j]".to_owned(),
            s if s.starts_with("ensemble_poincare_delta") => "ensemble_poincare_*[k,i]".to_owned(),
            s => format!("{s}[k]"),
        }
    };
    let names = |keep: &dyn Fn(&Variable) -> bool| -> BTreeSet<String> {
        GEAR_VARIABLES
            .iter()
            .filter(|v| keep(v) && (!v.name.starts_with("poincare_") || v.name == "poincare_count"))
            .map(|v| listed(v.name))
            .collect()
    };
    use combining_gear::variables::Variability;
    assert_eq!(
        segment(0),
        names(&|v| v.causality == Causality::Parameter),
        "parameters"
    );
    assert_eq!(
        segment(1),
        names(&|v| v.causality == Causality::Input),
        "inputs"
    );
    let mut outputs = segment(2);
    assert!(
        outputs.remove("poincare_*[k]"),
        "the recorder outputs are listed"
    );
    assert_eq!(
        outputs,
        names(&|v| v.causality == Causality::Output),
        "outputs"
    );
    assert!(GEAR_VARIABLES
        .iter()
        .filter(|v| v.name.starts_with("poincare_") && v.name != "poincare_count")
        .all(|v| v.causality == Causality::Output && v.name.ends_with(']')));
    assert_eq!(
        segment(3),
        names(&|v| v.causality == Causality::CalculatedParameter),
        "calculated parameters"
    );
    assert_eq!(
        segment(4),
        names(&|v| v.causality == Causality::Parameter && v.variability == Variability::Tunable),
        "tunable parameters"
    );
}

#[test]
fn readme_partner_variable_lists_are_their_tables() {
    use combining_gear::partners::{load::LOAD_INFO, motor::MOTOR_INFO, shaft::SHAFT_INFO};
    let readme = std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("README.md"))
        .expect("README.md");
    for info in [&MOTOR_INFO, &LOAD_INFO, &SHAFT_INFO] {
        let head = format!("- **{} variables**", info.identifier);
        let start = readme
            .find(&head)
            .unwrap_or_else(|| panic!("the bullet {head:?}"));
        let rest = &readme[start + 2..];
        // The bullet runs to the next bullet or the end of the list, whichever comes first.
        let end = ["\n- **", "\n\n"]
            .iter()
            .filter_map(|m| rest.find(m))
            .min()
            .expect("the bullet's end");
        let bullet = &rest[..end];
        let keywords = [
            "parameters `",
            "inputs `",
            "outputs `",
            "calculated parameters",
        ];
        let mut at = Vec::new();
        let mut from = 0;
        for k in keywords {
            let i = from
                + bullet[from..]
                    .find(k)
                    .unwrap_or_else(|| panic!("{}: {k:?} in the bullet", info.identifier));
            at.push(i);
            from = i + k.len();
        }
        let segment = |j: usize| {
            let end = at.get(j + 1).copied().unwrap_or(bullet.len());
            listed_names(&bullet[at[j]..end])
        };
        let names = |c: Causality| -> BTreeSet<String> {
            info.variables
                .iter()
                .filter(|v| v.causality == c)
                .map(|v| v.name.to_owned())
                .collect()
        };
        let id = info.identifier;
        assert_eq!(segment(0), names(Causality::Parameter), "{id} parameters");
        assert_eq!(segment(1), names(Causality::Input), "{id} inputs");
        assert_eq!(segment(2), names(Causality::Output), "{id} outputs");
        assert_eq!(
            segment(3),
            names(Causality::CalculatedParameter),
            "{id} calculated parameters"
        );
    }
}

#[test]
fn committed_fmi3_file_equals_the_rendering_and_reads_back_as_the_table() {
    use combining_gear::description::fmi3;
    for info in models() {
        let relative = fmi3::committed_path(info);
        let path = Path::new(env!("CARGO_MANIFEST_DIR")).join(&relative);
        let committed = std::fs::read_to_string(&path).unwrap_or_else(|e| {
            panic!("{relative} cannot be read ({e}); run ./scripts/package to generate it")
        });
        let rendered = fmi3::render(info).expect("the table renders for FMI 3.0");
        assert!(
            committed == rendered,
            "{relative} differs from the FMI 3.0 rendering of the {} variable table; \
             run ./scripts/package to regenerate it and commit the result",
            info.identifier
        );

        // Read back with the event reader: every row of the table is exactly one scalar of
        // the same name or one element of an array whose dimensions multiply to its rows.
        let mut reader = Reader::from_str(&committed);
        let mut variables: Vec<(String, HashMap<String, String>, Vec<usize>)> = Vec::new();
        let mut in_variables = false;
        let mut root = HashMap::new();
        let mut event_indicators = 0;
        loop {
            match reader.read_event().expect("well-formed XML") {
                Event::Eof => break,
                Event::Start(e) | Event::Empty(e) => {
                    let name = String::from_utf8_lossy(e.name().as_ref()).into_owned();
                    match name.as_str() {
                        "fmiModelDescription" => root = attributes(&e),
                        "ModelVariables" => in_variables = true,
                        "Dimension" => {
                            let start = attributes(&e)["start"].parse().expect("a size");
                            variables.last_mut().expect("a variable").2.push(start);
                        }
                        "EventIndicator" => event_indicators += 1,
                        _ if in_variables => variables.push((name, attributes(&e), Vec::new())),
                        _ => {}
                    }
                }
                Event::End(e) if e.name().as_ref() == b"ModelVariables" => in_variables = false,
                _ => {}
            }
        }
        assert_eq!(root["fmiVersion"], "3.0");
        assert_eq!(root["instantiationToken"], info.guid());
        assert_eq!(event_indicators, info.event_indicators.len());
        let mut covered = BTreeSet::new();
        for (ty, attrs, dims) in &variables {
            let vr: u32 = attrs["valueReference"].parse().expect("a value reference");
            let n: usize = dims.iter().product();
            match info.variable(vr) {
                Some(first) if dims.is_empty() => {
                    assert_eq!(attrs["name"], first.name);
                    covered.insert(vr);
                }
                Some(first) => {
                    let base = first.name.split('[').next().expect("a family name");
                    assert!(
                        attrs["name"].starts_with(base),
                        "{} of {base}",
                        attrs["name"]
                    );
                    for k in 0..n as u32 {
                        let row = info.variable(vr + k).expect("an element row");
                        assert!(row.name.starts_with(&format!("{base}[")), "{}", row.name);
                        assert_eq!(
                            attrs["causality"],
                            causality_name(row.causality),
                            "{}",
                            row.name
                        );
                        assert!(covered.insert(vr + k), "{} twice", row.name);
                    }
                }
                None => assert!(
                    matches!(attrs["causality"].as_str(), "independent" | "local"),
                    "{ty} {attrs:?} is not a row of the table"
                ),
            }
        }
        assert_eq!(covered.len(), info.variables.len(), "{}", info.identifier);
    }
}
