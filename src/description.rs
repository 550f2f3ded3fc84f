//! Renders `modelDescription.xml` (FMI 2.0 Co-Simulation, and Model Exchange for a model
//! with continuous states) from a model's variable table.
//!
//! The XML is produced by serialising the structs below with serde and quick-xml, never by
//! concatenating markup, so escaping and well-formedness are the library's business. The
//! output is reproducible: no generation date, numbers in their shortest round-trip form,
//! 2-space indentation, a trailing newline. Rendering also checks the table against the
//! rules of the standard that the type system does not (unit names, start types, start
//! values inside their ranges, unique names and value references) and refuses a table that
//! breaks them.
//!
//! The committed file is drift-checked: `tests/model_description.rs` compares it with
//! [`render`], and `cargo run --bin package -- --check` does the same for every model.
#![forbid(unsafe_code)]

use crate::variables::{
    Bound, Causality, Initial, ModelInfo, Start, Unit, VarType, Variability, Variable, UNITS,
};
use quick_xml::events::{BytesDecl, BytesText, Event};
use quick_xml::se::{QuoteLevel, Serializer};
use serde::Serialize;
use std::collections::HashSet;

pub mod fmi3;

/// The `generationTool` attribute.
pub const GENERATION_TOOL: &str = "CombiningGear packager";

/// Why a variable table cannot be rendered.
#[derive(Debug, thiserror::Error)]
pub enum DescriptionError {
    /// Two variables share a name (FMI 2.0 §2.2.7: names are unique).
    #[error("variable name {name:?} is used twice")]
    DuplicateName {
        /// The name.
        name: &'static str,
    },
    /// Two variables share a value reference (the table has no aliases).
    #[error("value reference {vr} is used by both {first:?} and {second:?}")]
    DuplicateValueReference {
        /// The value reference.
        vr: u32,
        /// The first variable with it.
        first: &'static str,
        /// The second variable with it.
        second: &'static str,
    },
    /// A unit that is not in [`UNITS`].
    #[error("variable {name:?}: unit {unit:?} is not in the unit table")]
    UnknownUnit {
        /// The variable.
        name: &'static str,
        /// The unit.
        unit: &'static str,
    },
    /// A display unit that its unit does not declare, or one without a unit.
    #[error("variable {name:?}: display unit {display:?} is not a display unit of unit {unit:?}")]
    UnknownDisplayUnit {
        /// The variable.
        name: &'static str,
        /// Its unit, if any.
        unit: Option<&'static str>,
        /// The display unit.
        display: &'static str,
    },
    /// A unit on a non-Real variable (FMI 2.0 `Integer` and `Boolean` have no unit).
    #[error("variable {name:?}: only Real variables may have a unit")]
    UnitOnNonReal {
        /// The variable.
        name: &'static str,
    },
    /// A start value of another type than the variable's.
    #[error("variable {name:?}: start value {start:?} does not fit its type {ty:?}")]
    StartType {
        /// The variable.
        name: &'static str,
        /// Its type.
        ty: VarType,
        /// The offending start value.
        start: Start,
    },
    /// A start value outside the variable's allowed range.
    #[error("variable {name:?}: start value {start} lies outside its range {range}")]
    StartOutOfRange {
        /// The variable.
        name: &'static str,
        /// The start value.
        start: f64,
        /// The range, as text.
        range: String,
    },
    /// A missing start value where FMI requires one (inputs, `initial="exact"`), or a start
    /// value where FMI forbids one (`initial="calculated"`).
    #[error("variable {name:?}: {problem}")]
    Start {
        /// The variable.
        name: &'static str,
        /// What is wrong.
        problem: &'static str,
    },
    /// An integer range bound that is not an `i32`.
    #[error("variable {name:?}: integer range bound {bound} is not a 32-bit integer")]
    IntegerBound {
        /// The variable.
        name: &'static str,
        /// The bound.
        bound: f64,
    },
    /// A number that XML could carry (`INF`, `NaN`) but that has no place in a table.
    #[error("{what}: {value} is not finite")]
    NonFinite {
        /// Where the number appears.
        what: String,
        /// The number.
        value: f64,
    },
    /// The XML serialiser failed.
    #[error("serialising the XML: {0}")]
    Serialize(#[from] quick_xml::SeError),
    /// Writing the XML declaration failed.
    #[error("writing the XML declaration: {0}")]
    Write(#[from] std::io::Error),
}

/// The path of a model's committed description relative to the repository root, from
/// the model registry (`modelDescription/<identifier>/modelDescription.xml` for a model
/// that is not registered).
pub fn committed_path(info: &ModelInfo) -> String {
    match crate::models::by_identifier(info.identifier) {
        Some(m) => m.description_path.to_owned(),
        None => format!("modelDescription/{}/modelDescription.xml", info.identifier),
    }
}

/// Renders the complete FMI 2.0 Co-Simulation `modelDescription.xml` of `info`.
///
/// The result starts with the XML declaration, is indented by two spaces and ends with a
/// newline. It depends on nothing but `info` and [`UNITS`], so rendering twice gives the same
/// bytes.
///
/// # Errors
/// [`DescriptionError`] when the table breaks a rule of the standard (see the variants) or
/// the serialiser fails.
pub fn render(info: &ModelInfo) -> Result<String, DescriptionError> {
    let doc = Document::build(info)?;
    write_document(&doc)
}

/// `doc` as a complete `modelDescription.xml` (of FMI 2.0 or 3.0): the XML declaration, the
/// "generated" comment, the root `fmiModelDescription` indented by two spaces, a final newline.
pub(crate) fn write_document<D: Serialize>(doc: &D) -> Result<String, DescriptionError> {
    let mut head = quick_xml::Writer::new(Vec::new());
    head.write_event(Event::Decl(BytesDecl::new("1.0", Some("UTF-8"), None)))?;
    head.write_event(Event::Text(BytesText::new("\n")))?;
    head.write_event(Event::Comment(BytesText::new(
        " Generated by ./scripts/package from the variable table in src/; do not edit by hand. ",
    )))?;
    head.write_event(Event::Text(BytesText::new("\n")))?;
    // Only ASCII and escaped text was written above.
    let mut xml = String::from_utf8_lossy(&head.into_inner()).into_owned();

    let mut ser = Serializer::with_root(&mut xml, Some("fmiModelDescription"))?;
    ser.indent(' ', 2);
    ser.set_quote_level(QuoteLevel::Partial);
    doc.serialize(ser)?;
    xml.push('\n');
    Ok(xml)
}

/// Formats a real so that it reads back as the same `f64` and is a valid `xs:double`:
/// Rust's shortest round-trip digits, positional for moderate magnitudes (`0.0001`,
/// `208000000`) and in exponent form otherwise (`1e-14`, `6.02e23`).
pub fn format_real(value: f64) -> Option<String> {
    if !value.is_finite() {
        return None;
    }
    let a = value.abs();
    Some(if a == 0.0 || (1e-5..1e16).contains(&a) {
        format!("{value}")
    } else {
        format!("{value:e}")
    })
}

fn real(value: f64, what: impl FnOnce() -> String) -> Result<String, DescriptionError> {
    format_real(value).ok_or_else(|| DescriptionError::NonFinite {
        what: what(),
        value,
    })
}

fn causality_name(c: Causality) -> &'static str {
    match c {
        Causality::Parameter => "parameter",
        Causality::CalculatedParameter => "calculatedParameter",
        Causality::Input => "input",
        Causality::Output => "output",
    }
}

fn variability_name(v: Variability) -> &'static str {
    match v {
        Variability::Fixed => "fixed",
        Variability::Tunable => "tunable",
        Variability::Continuous => "continuous",
        Variability::Discrete => "discrete",
    }
}

fn initial_name(i: Initial) -> &'static str {
    match i {
        Initial::Exact => "exact",
        Initial::Calculated => "calculated",
    }
}

/// The unit-table entry of a unit name.
fn unit_of(name: &'static str, unit: &'static str) -> Result<&'static Unit, DescriptionError> {
    UNITS
        .iter()
        .find(|u| u.name == unit)
        .ok_or(DescriptionError::UnknownUnit { name, unit })
}

/// The root element `fmiModelDescription`.
#[derive(Serialize)]
struct Document<'a> {
    #[serde(rename = "@fmiVersion")]
    fmi_version: &'static str,
    #[serde(rename = "@modelName")]
    model_name: &'a str,
    #[serde(rename = "@guid")]
    guid: String,
    #[serde(rename = "@description")]
    description: &'a str,
    #[serde(rename = "@generationTool")]
    generation_tool: &'static str,
    #[serde(rename = "@variableNamingConvention")]
    variable_naming_convention: &'static str,
    #[serde(rename = "@numberOfEventIndicators")]
    number_of_event_indicators: usize,
    #[serde(rename = "ModelExchange", skip_serializing_if = "Option::is_none")]
    model_exchange: Option<ModelExchange<'a>>,
    #[serde(rename = "CoSimulation")]
    co_simulation: CoSimulation<'a>,
    #[serde(rename = "UnitDefinitions", skip_serializing_if = "Option::is_none")]
    unit_definitions: Option<UnitDefinitions>,
    #[serde(rename = "LogCategories")]
    log_categories: LogCategories,
    #[serde(rename = "DefaultExperiment")]
    default_experiment: DefaultExperiment,
    #[serde(rename = "ModelVariables")]
    model_variables: ModelVariables<'a>,
    #[serde(rename = "ModelStructure")]
    model_structure: ModelStructure,
}

/// `CoSimulation`: the capability flags (FMI 2.0 §4.3.1).
#[derive(Serialize)]
struct CoSimulation<'a> {
    #[serde(rename = "@modelIdentifier")]
    model_identifier: &'a str,
    #[serde(rename = "@needsExecutionTool")]
    needs_execution_tool: bool,
    #[serde(rename = "@canHandleVariableCommunicationStepSize")]
    can_handle_variable_communication_step_size: bool,
    #[serde(rename = "@canInterpolateInputs")]
    can_interpolate_inputs: bool,
    #[serde(rename = "@maxOutputDerivativeOrder")]
    max_output_derivative_order: u32,
    /// The standard's own spelling.
    #[serde(rename = "@canRunAsynchronuously")]
    can_run_asynchronuously: bool,
    #[serde(rename = "@canBeInstantiatedOnlyOncePerProcess")]
    can_be_instantiated_only_once_per_process: bool,
    #[serde(rename = "@canNotUseMemoryManagementFunctions")]
    can_not_use_memory_management_functions: bool,
    #[serde(rename = "@canGetAndSetFMUstate")]
    can_get_and_set_fmu_state: bool,
    #[serde(rename = "@canSerializeFMUstate")]
    can_serialize_fmu_state: bool,
    #[serde(rename = "@providesDirectionalDerivative")]
    provides_directional_derivative: bool,
}

/// `ModelExchange`: the capability flags (FMI 2.0 §3.3), for the same binary.
#[derive(Serialize)]
struct ModelExchange<'a> {
    #[serde(rename = "@modelIdentifier")]
    model_identifier: &'a str,
    #[serde(rename = "@needsExecutionTool")]
    needs_execution_tool: bool,
    #[serde(rename = "@completedIntegratorStepNotNeeded")]
    completed_integrator_step_not_needed: bool,
    #[serde(rename = "@canBeInstantiatedOnlyOncePerProcess")]
    can_be_instantiated_only_once_per_process: bool,
    #[serde(rename = "@canNotUseMemoryManagementFunctions")]
    can_not_use_memory_management_functions: bool,
    #[serde(rename = "@canGetAndSetFMUstate")]
    can_get_and_set_fmu_state: bool,
    #[serde(rename = "@canSerializeFMUstate")]
    can_serialize_fmu_state: bool,
    #[serde(rename = "@providesDirectionalDerivative")]
    provides_directional_derivative: bool,
}

#[derive(Serialize)]
struct UnitDefinitions {
    #[serde(rename = "Unit")]
    units: Vec<UnitElement>,
}

#[derive(Serialize)]
struct UnitElement {
    #[serde(rename = "@name")]
    name: &'static str,
    #[serde(rename = "BaseUnit")]
    base_unit: BaseUnit,
    #[serde(rename = "DisplayUnit", skip_serializing_if = "Option::is_none")]
    display_unit: Option<DisplayUnit>,
}

/// SI base-unit exponents; zero exponents are left out (their default).
#[derive(Serialize)]
struct BaseUnit {
    #[serde(rename = "@kg", skip_serializing_if = "Option::is_none")]
    kg: Option<i32>,
    #[serde(rename = "@m", skip_serializing_if = "Option::is_none")]
    m: Option<i32>,
    #[serde(rename = "@s", skip_serializing_if = "Option::is_none")]
    s: Option<i32>,
    #[serde(rename = "@rad", skip_serializing_if = "Option::is_none")]
    rad: Option<i32>,
}

#[derive(Serialize)]
struct DisplayUnit {
    #[serde(rename = "@name")]
    name: &'static str,
    #[serde(rename = "@factor")]
    factor: String,
}

#[derive(Serialize)]
struct LogCategories {
    #[serde(rename = "Category")]
    categories: Vec<Category>,
}

#[derive(Serialize)]
struct Category {
    #[serde(rename = "@name")]
    name: &'static str,
    #[serde(rename = "@description")]
    description: &'static str,
}

#[derive(Serialize)]
struct DefaultExperiment {
    #[serde(rename = "@startTime")]
    start_time: String,
    #[serde(rename = "@stopTime")]
    stop_time: String,
    #[serde(rename = "@stepSize")]
    step_size: String,
}

#[derive(Serialize)]
struct ModelVariables<'a> {
    #[serde(rename = "ScalarVariable")]
    variables: Vec<ScalarVariable<'a>>,
}

#[derive(Serialize)]
struct ScalarVariable<'a> {
    #[serde(rename = "@name")]
    name: &'a str,
    #[serde(rename = "@valueReference")]
    value_reference: u32,
    #[serde(rename = "@description", skip_serializing_if = "str::is_empty")]
    description: &'a str,
    #[serde(rename = "@causality")]
    causality: &'static str,
    #[serde(rename = "@variability")]
    variability: &'static str,
    #[serde(rename = "@initial", skip_serializing_if = "Option::is_none")]
    initial: Option<&'static str>,
    /// The type element; its variant name is the element name.
    #[serde(rename = "$value")]
    typed: Typed,
}

/// The child element of a `ScalarVariable`, named by its variant.
#[derive(Serialize)]
enum Typed {
    Real(RealElement),
    Integer(IntegerElement),
    Boolean(BooleanElement),
}

#[derive(Serialize)]
struct RealElement {
    #[serde(rename = "@unit", skip_serializing_if = "Option::is_none")]
    unit: Option<&'static str>,
    #[serde(rename = "@displayUnit", skip_serializing_if = "Option::is_none")]
    display_unit: Option<&'static str>,
    #[serde(rename = "@min", skip_serializing_if = "Option::is_none")]
    min: Option<String>,
    #[serde(rename = "@max", skip_serializing_if = "Option::is_none")]
    max: Option<String>,
    #[serde(rename = "@start", skip_serializing_if = "Option::is_none")]
    start: Option<String>,
    /// The 1-based ModelVariables index of the state this is the derivative of.
    #[serde(rename = "@derivative", skip_serializing_if = "Option::is_none")]
    derivative: Option<usize>,
}

#[derive(Serialize)]
struct IntegerElement {
    #[serde(rename = "@min", skip_serializing_if = "Option::is_none")]
    min: Option<i32>,
    #[serde(rename = "@max", skip_serializing_if = "Option::is_none")]
    max: Option<i32>,
    #[serde(rename = "@start", skip_serializing_if = "Option::is_none")]
    start: Option<i32>,
}

#[derive(Serialize)]
struct BooleanElement {
    #[serde(rename = "@start", skip_serializing_if = "Option::is_none")]
    start: Option<bool>,
}

#[derive(Serialize)]
struct ModelStructure {
    #[serde(rename = "Outputs", skip_serializing_if = "Option::is_none")]
    outputs: Option<Unknowns>,
    #[serde(rename = "Derivatives", skip_serializing_if = "Option::is_none")]
    derivatives: Option<Unknowns>,
    #[serde(rename = "InitialUnknowns", skip_serializing_if = "Option::is_none")]
    initial_unknowns: Option<Unknowns>,
}

/// A list of `Unknown` elements; absent when empty, since the schema wants at least one.
#[derive(Serialize)]
struct Unknowns {
    #[serde(rename = "Unknown")]
    unknowns: Vec<Unknown>,
}

impl Unknowns {
    fn of(indices: Vec<usize>) -> Option<Self> {
        (!indices.is_empty()).then(|| Unknowns {
            unknowns: indices.into_iter().map(|index| Unknown { index }).collect(),
        })
    }
}

/// One unknown by its 1-based index in ModelVariables; no `dependencies` attribute, which
/// declares a dependence on every known (FMI 2.0 §2.2.8), true of this ODE.
#[derive(Serialize)]
struct Unknown {
    #[serde(rename = "@index")]
    index: usize,
}

impl<'a> Document<'a> {
    fn build(info: &'a ModelInfo) -> Result<Self, DescriptionError> {
        check_unique(info.variables)?;
        let (start, stop, step) = info.default_experiment;
        let variables = info
            .variables
            .iter()
            .map(|v| scalar_variable(info, v))
            .collect::<Result<Vec<_>, _>>()?;
        Ok(Document {
            fmi_version: "2.0",
            model_name: info.identifier,
            guid: info.guid(),
            description: info.description,
            generation_tool: GENERATION_TOOL,
            variable_naming_convention: "flat",
            number_of_event_indicators: info.event_indicators.len(),
            model_exchange: info.provides_model_exchange().then_some(ModelExchange {
                model_identifier: info.identifier,
                needs_execution_tool: false,
                completed_integrator_step_not_needed: true,
                can_be_instantiated_only_once_per_process: false,
                can_not_use_memory_management_functions: true,
                can_get_and_set_fmu_state: true,
                can_serialize_fmu_state: true,
                // The Jacobian of the derivatives (`ModelExchange::directional_derivative`),
                // for a model with continuous states.
                provides_directional_derivative: info.provides_directional_derivative(),
            }),
            co_simulation: CoSimulation {
                model_identifier: info.identifier,
                needs_execution_tool: false,
                can_handle_variable_communication_step_size: true,
                can_interpolate_inputs: false,
                max_output_derivative_order: 0,
                can_run_asynchronuously: false,
                can_be_instantiated_only_once_per_process: false,
                can_not_use_memory_management_functions: true,
                can_get_and_set_fmu_state: true,
                can_serialize_fmu_state: true,
                provides_directional_derivative: false,
            },
            unit_definitions: unit_definitions(info.variables)?,
            log_categories: log_categories(),
            default_experiment: default_experiment(start, stop, step)?,
            model_variables: ModelVariables { variables },
            model_structure: model_structure(info.variables),
        })
    }
}

/// The log categories of the boundary, for `LogCategories`.
fn log_categories() -> LogCategories {
    LogCategories {
        categories: crate::fmi2::boundary::Category::ALL
            .iter()
            .map(|c| Category {
                name: c.name(),
                description: c.description(),
            })
            .collect(),
    }
}

/// `DefaultExperiment` with start, stop and step `[s]`.
fn default_experiment(
    start: f64,
    stop: f64,
    step: f64,
) -> Result<DefaultExperiment, DescriptionError> {
    Ok(DefaultExperiment {
        start_time: real(start, || "DefaultExperiment startTime".into())?,
        stop_time: real(stop, || "DefaultExperiment stopTime".into())?,
        step_size: real(step, || "DefaultExperiment stepSize".into())?,
    })
}

fn check_unique(variables: &[Variable]) -> Result<(), DescriptionError> {
    let mut names = HashSet::new();
    for (i, v) in variables.iter().enumerate() {
        if !names.insert(v.name) {
            return Err(DescriptionError::DuplicateName { name: v.name });
        }
        if let Some(first) = variables[..i].iter().find(|w| w.vr == v.vr) {
            return Err(DescriptionError::DuplicateValueReference {
                vr: v.vr,
                first: first.name,
                second: v.name,
            });
        }
    }
    Ok(())
}

/// The units the variables use, in the order of [`UNITS`]; `None` when there are none.
fn unit_definitions(variables: &[Variable]) -> Result<Option<UnitDefinitions>, DescriptionError> {
    let mut used = HashSet::new();
    for v in variables {
        if let Some(unit) = v.unit {
            used.insert(unit_of(v.name, unit)?.name);
        }
    }
    let nonzero = |e: i32| (e != 0).then_some(e);
    let units = UNITS
        .iter()
        .filter(|u| used.contains(u.name))
        .map(|u| {
            let display_unit = match u.display {
                Some((name, factor)) => Some(DisplayUnit {
                    name,
                    factor: real(factor, || format!("factor of display unit {name}"))?,
                }),
                None => None,
            };
            Ok(UnitElement {
                name: u.name,
                base_unit: BaseUnit {
                    kg: nonzero(u.kg),
                    m: nonzero(u.m),
                    s: nonzero(u.s),
                    rad: nonzero(u.rad),
                },
                display_unit,
            })
        })
        .collect::<Result<Vec<_>, DescriptionError>>()?;
    Ok((!units.is_empty()).then_some(UnitDefinitions { units }))
}

/// The `ScalarVariable` of one table row of `info`, after checking its unit and start value.
fn scalar_variable<'a>(
    info: &ModelInfo,
    v: &'a Variable,
) -> Result<ScalarVariable<'a>, DescriptionError> {
    let name = v.name;
    if v.ty != VarType::Real && v.unit.is_some() {
        return Err(DescriptionError::UnitOnNonReal { name });
    }
    if let Some(display) = v.display_unit {
        let declared = match v.unit {
            Some(unit) => unit_of(name, unit)?.display.map(|(d, _)| d),
            None => None,
        };
        if declared != Some(display) {
            return Err(DescriptionError::UnknownDisplayUnit {
                name,
                unit: v.unit,
                display,
            });
        }
    }
    let needs_start = v.causality == Causality::Input || v.initial == Some(Initial::Exact);
    let forbids_start = v.initial == Some(Initial::Calculated);
    match (v.start, needs_start, forbids_start) {
        (Start::None, true, _) => {
            return Err(DescriptionError::Start {
                name,
                problem: "an input or initial=\"exact\" variable needs a start value",
            })
        }
        (Start::None, ..) => {}
        (_, _, true) => {
            return Err(DescriptionError::Start {
                name,
                problem: "an initial=\"calculated\" variable must not have a start value",
            })
        }
        _ => {}
    }
    let start_in_range = |s: f64| {
        if v.range.contains(s) {
            Ok(())
        } else {
            Err(DescriptionError::StartOutOfRange {
                name,
                start: s,
                range: v.range.to_string(),
            })
        }
    };
    // FMI 2.0 `min`/`max` are inclusive; an exclusive bound is enforced by the setters only.
    let bounded = v.causality == Causality::Parameter;
    let inclusive = |b: Bound| match b {
        Bound::Inclusive(x) if bounded => Some(x),
        _ => None,
    };
    let typed = match (v.ty, v.start) {
        (VarType::Real, start @ (Start::None | Start::Real(_))) => {
            let start = match start {
                Start::Real(s) => {
                    start_in_range(s)?;
                    Some(real(s, || format!("start of {name}"))?)
                }
                _ => None,
            };
            let bound = |b: Bound, which: &str| {
                inclusive(b)
                    .map(|x| real(x, || format!("{which} of {name}")))
                    .transpose()
            };
            let derivative = match v.derivative_of {
                Some(state) => Some(
                    info.variables
                        .iter()
                        .position(|s| s.vr == state && s.ty == VarType::Real)
                        .map(|i| i + 1)
                        .ok_or(DescriptionError::Start {
                            name,
                            problem: "the derivative of a value reference that is no Real variable",
                        })?,
                ),
                None => None,
            };
            Typed::Real(RealElement {
                unit: v.unit,
                display_unit: v.display_unit,
                min: bound(v.range.min, "min")?,
                max: bound(v.range.max, "max")?,
                start,
                derivative,
            })
        }
        (VarType::Integer, start @ (Start::None | Start::Integer(_))) => {
            let start = match start {
                Start::Integer(s) => {
                    start_in_range(f64::from(s))?;
                    Some(s)
                }
                _ => None,
            };
            let bound = |b: Bound| inclusive(b).map(|x| integer_bound(name, x)).transpose();
            Typed::Integer(IntegerElement {
                min: bound(v.range.min)?,
                max: bound(v.range.max)?,
                start,
            })
        }
        (VarType::Boolean, Start::None) => Typed::Boolean(BooleanElement { start: None }),
        (VarType::Boolean, Start::Boolean(s)) => Typed::Boolean(BooleanElement { start: Some(s) }),
        (ty, start) => return Err(DescriptionError::StartType { name, ty, start }),
    };
    Ok(ScalarVariable {
        name,
        value_reference: v.vr,
        description: v.description,
        causality: causality_name(v.causality),
        variability: variability_name(v.variability),
        initial: v.initial.map(initial_name),
        typed,
    })
}

/// An inclusive range bound of an Integer variable as the `i32` it must be.
fn integer_bound(name: &'static str, bound: f64) -> Result<i32, DescriptionError> {
    if bound.fract() == 0.0 && (f64::from(i32::MIN)..=f64::from(i32::MAX)).contains(&bound) {
        // Integral and in range: the conversion is exact.
        Ok(bound as i32)
    } else {
        Err(DescriptionError::IntegerBound { name, bound })
    }
}

/// The 1-based ModelVariables indices of the outputs, and of the initial unknowns: the
/// outputs with `initial="calculated"` and every calculated parameter (FMI 2.0 §2.2.8), in
/// ascending order.
pub fn structure_indices(variables: &[Variable]) -> (Vec<usize>, Vec<usize>) {
    let indexed = || variables.iter().enumerate().map(|(i, v)| (i + 1, v));
    let outputs = indexed()
        .filter(|(_, v)| v.causality == Causality::Output)
        .map(|(i, _)| i)
        .collect();
    let initial_unknowns = indexed()
        .filter(|(_, v)| match v.causality {
            Causality::Output => v.initial == Some(Initial::Calculated),
            Causality::CalculatedParameter => true,
            Causality::Parameter | Causality::Input => false,
        })
        .map(|(i, _)| i)
        .collect();
    (outputs, initial_unknowns)
}

/// The 1-based ModelVariables indices of the state derivatives, in the order of the state
/// vector (FMI 2.0 §2.2.8: `Derivatives` lists every one, and that order is the state
/// vector's).
pub fn derivative_indices(variables: &[Variable]) -> Vec<usize> {
    variables
        .iter()
        .enumerate()
        .filter(|(_, v)| v.derivative_of.is_some())
        .map(|(i, _)| i + 1)
        .collect()
}

fn model_structure(variables: &[Variable]) -> ModelStructure {
    let (outputs, initial_unknowns) = structure_indices(variables);
    ModelStructure {
        outputs: Unknowns::of(outputs),
        derivatives: Unknowns::of(derivative_indices(variables)),
        initial_unknowns: Unknowns::of(initial_unknowns),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reals_round_trip_and_read_as_xs_double() {
        for x in [
            0.0,
            -0.0,
            1.0,
            1e-4,
            3e-3,
            2.08e8,
            1.21e9,
            1e-14,
            1e-2,
            0.097_863,
            3.262_1e-4,
            57.295_779_513_082_32,
            1e16,
            1e300,
            5e-324,
            -1e6,
        ] {
            let s = format_real(x).unwrap();
            assert_eq!(s.parse::<f64>().unwrap().to_bits(), x.to_bits(), "{s}");
            assert!(
                s.chars()
                    .all(|c| c.is_ascii_digit() || matches!(c, '-' | '.' | 'e')),
                "{s}"
            );
        }
        assert_eq!(format_real(1e-4).unwrap(), "0.0001");
        assert_eq!(format_real(1e-14).unwrap(), "1e-14");
        assert_eq!(format_real(2.08e8).unwrap(), "208000000");
        assert_eq!(format_real(f64::NAN), None);
        assert_eq!(format_real(f64::INFINITY), None);
    }

    #[test]
    fn rendering_is_reproducible() {
        let a = render(&crate::gear::GEAR_INFO).unwrap();
        let b = render(&crate::gear::GEAR_INFO).unwrap();
        assert_eq!(a, b);
        assert!(a.starts_with("<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n"));
        assert!(a.ends_with("</fmiModelDescription>\n"));
    }
}
