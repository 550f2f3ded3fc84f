//! Renders the FMI 3.0 `modelDescription.xml` of a model from the same variable table as the
//! FMI 2.0 one, through the array view of [`crate::fmi3::layout::Layout`]: the families of
//! numbered rows are array variables with a `<Dimension start="…"/>` each, `time` is the
//! independent variable, and each event indicator is a local variable named in
//! `<ModelStructure><EventIndicator>`. The instantiation token is the FMI 2.0 GUID, so one
//! binary recognises the model under both standards.
//!
//! Rendering runs the checks of the FMI 2.0 renderer on every row first (units, start
//! types and ranges, unique names and value references), so a table that one standard
//! refuses the other does too. The output is reproducible in the same way.

use super::{
    check_unique, real, scalar_variable, unit_definitions, Bound, Causality, DescriptionError,
    Initial, ModelInfo, Start, UnitDefinitions, VarType, Variability, GENERATION_TOOL,
};
use crate::fmi3::layout::{Fmi3Variable, Layout, Role};
use crate::fmi3::names::fmi3_wording;
use serde::Serialize;

/// Where the committed FMI 3.0 description of a model lives, relative to the repository
/// root.
pub fn committed_path(info: &ModelInfo) -> String {
    format!(
        "modelDescription/fmi3/{}/modelDescription.xml",
        info.identifier
    )
}

/// Renders the complete FMI 3.0 `modelDescription.xml` of `info` (Co-Simulation, and Model
/// Exchange for a model with continuous states).
///
/// # Errors
/// [`DescriptionError`] when the table breaks a rule of the standard or the serialiser fails.
pub fn render(info: &ModelInfo) -> Result<String, DescriptionError> {
    check_unique(info.variables)?;
    for v in info.variables {
        scalar_variable(info, v)?;
    }
    let layout = Layout::of(info);
    let doc = Document::build(info, &layout)?;
    super::write_document(&doc)
}

#[derive(Serialize)]
struct Document<'a> {
    #[serde(rename = "@fmiVersion")]
    fmi_version: &'static str,
    #[serde(rename = "@modelName")]
    model_name: &'a str,
    #[serde(rename = "@instantiationToken")]
    instantiation_token: String,
    #[serde(rename = "@description")]
    description: &'a str,
    #[serde(rename = "@generationTool")]
    generation_tool: &'static str,
    #[serde(rename = "@variableNamingConvention")]
    variable_naming_convention: &'static str,
    #[serde(rename = "ModelExchange", skip_serializing_if = "Option::is_none")]
    model_exchange: Option<ModelExchange<'a>>,
    #[serde(rename = "CoSimulation")]
    co_simulation: CoSimulation<'a>,
    #[serde(rename = "UnitDefinitions", skip_serializing_if = "Option::is_none")]
    unit_definitions: Option<UnitDefinitions>,
    #[serde(rename = "LogCategories")]
    log_categories: Fmi3LogCategories,
    #[serde(rename = "DefaultExperiment")]
    default_experiment: super::DefaultExperiment,
    #[serde(rename = "ModelVariables")]
    model_variables: ModelVariables,
    #[serde(rename = "ModelStructure")]
    model_structure: ModelStructure,
}

/// `LogCategories`, described in FMI 3.0 words.
#[derive(Serialize)]
struct Fmi3LogCategories {
    #[serde(rename = "Category")]
    categories: Vec<Fmi3Category>,
}

#[derive(Serialize)]
struct Fmi3Category {
    #[serde(rename = "@name")]
    name: &'static str,
    #[serde(rename = "@description")]
    description: String,
}

/// `ModelExchange` (FMI 3.0 §3.3).
#[derive(Serialize)]
struct ModelExchange<'a> {
    #[serde(rename = "@modelIdentifier")]
    model_identifier: &'a str,
    #[serde(rename = "@needsExecutionTool")]
    needs_execution_tool: bool,
    #[serde(rename = "@canBeInstantiatedOnlyOncePerProcess")]
    can_be_instantiated_only_once_per_process: bool,
    #[serde(rename = "@canGetAndSetFMUState")]
    can_get_and_set_fmu_state: bool,
    #[serde(rename = "@canSerializeFMUState")]
    can_serialize_fmu_state: bool,
    #[serde(rename = "@providesDirectionalDerivatives")]
    provides_directional_derivatives: bool,
    #[serde(rename = "@providesAdjointDerivatives")]
    provides_adjoint_derivatives: bool,
    #[serde(rename = "@providesPerElementDependencies")]
    provides_per_element_dependencies: bool,
    #[serde(rename = "@needsCompletedIntegratorStep")]
    needs_completed_integrator_step: bool,
    #[serde(rename = "@providesEvaluateDiscreteStates")]
    provides_evaluate_discrete_states: bool,
}

/// `CoSimulation` (FMI 3.0 §4.3).
#[derive(Serialize)]
struct CoSimulation<'a> {
    #[serde(rename = "@modelIdentifier")]
    model_identifier: &'a str,
    #[serde(rename = "@needsExecutionTool")]
    needs_execution_tool: bool,
    #[serde(rename = "@canBeInstantiatedOnlyOncePerProcess")]
    can_be_instantiated_only_once_per_process: bool,
    #[serde(rename = "@canGetAndSetFMUState")]
    can_get_and_set_fmu_state: bool,
    #[serde(rename = "@canSerializeFMUState")]
    can_serialize_fmu_state: bool,
    #[serde(rename = "@providesDirectionalDerivatives")]
    provides_directional_derivatives: bool,
    #[serde(rename = "@providesAdjointDerivatives")]
    provides_adjoint_derivatives: bool,
    #[serde(rename = "@providesPerElementDependencies")]
    provides_per_element_dependencies: bool,
    #[serde(rename = "@canHandleVariableCommunicationStepSize")]
    can_handle_variable_communication_step_size: bool,
    #[serde(rename = "@maxOutputDerivativeOrder")]
    max_output_derivative_order: u32,
    #[serde(rename = "@providesIntermediateUpdate")]
    provides_intermediate_update: bool,
    #[serde(rename = "@mightReturnEarlyFromDoStep")]
    might_return_early_from_do_step: bool,
    #[serde(rename = "@canReturnEarlyAfterIntermediateUpdate")]
    can_return_early_after_intermediate_update: bool,
    #[serde(rename = "@hasEventMode")]
    has_event_mode: bool,
    #[serde(rename = "@providesEvaluateDiscreteStates")]
    provides_evaluate_discrete_states: bool,
}

#[derive(Serialize)]
struct ModelVariables {
    #[serde(rename = "$value")]
    variables: Vec<Var>,
}

/// One variable; the variant name is the element name.
#[derive(Serialize)]
enum Var {
    Float64(Float64),
    Int32(Int32),
    Boolean(Boolean),
}

/// The attributes every variable element has.
#[derive(Serialize)]
struct Common {
    #[serde(rename = "@name")]
    name: String,
    #[serde(rename = "@valueReference")]
    value_reference: u32,
    #[serde(rename = "@description", skip_serializing_if = "String::is_empty")]
    description: String,
    #[serde(rename = "@causality")]
    causality: &'static str,
    #[serde(rename = "@variability")]
    variability: &'static str,
    #[serde(rename = "@initial", skip_serializing_if = "Option::is_none")]
    initial: Option<&'static str>,
}

#[derive(Serialize)]
struct Dimension {
    #[serde(rename = "@start")]
    start: usize,
}

#[derive(Serialize)]
struct Float64 {
    #[serde(flatten)]
    common: Common,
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
    /// The value reference of the state this is the derivative of.
    #[serde(rename = "@derivative", skip_serializing_if = "Option::is_none")]
    derivative: Option<u32>,
    #[serde(rename = "Dimension", skip_serializing_if = "Vec::is_empty")]
    dimensions: Vec<Dimension>,
}

#[derive(Serialize)]
struct Int32 {
    #[serde(flatten)]
    common: Common,
    #[serde(rename = "@min", skip_serializing_if = "Option::is_none")]
    min: Option<String>,
    #[serde(rename = "@max", skip_serializing_if = "Option::is_none")]
    max: Option<String>,
    #[serde(rename = "@start", skip_serializing_if = "Option::is_none")]
    start: Option<String>,
    #[serde(rename = "Dimension", skip_serializing_if = "Vec::is_empty")]
    dimensions: Vec<Dimension>,
}

#[derive(Serialize)]
struct Boolean {
    #[serde(flatten)]
    common: Common,
    #[serde(rename = "@start", skip_serializing_if = "Option::is_none")]
    start: Option<String>,
    #[serde(rename = "Dimension", skip_serializing_if = "Vec::is_empty")]
    dimensions: Vec<Dimension>,
}

#[derive(Serialize)]
struct ModelStructure {
    #[serde(rename = "Output")]
    outputs: Vec<Unknown>,
    #[serde(rename = "ContinuousStateDerivative")]
    derivatives: Vec<Unknown>,
    #[serde(rename = "InitialUnknown")]
    initial_unknowns: Vec<Unknown>,
    #[serde(rename = "EventIndicator")]
    event_indicators: Vec<Unknown>,
}

/// One unknown by its value reference; no `dependencies`, which declares a dependence on
/// every known (true of this ODE).
#[derive(Serialize)]
struct Unknown {
    #[serde(rename = "@valueReference")]
    value_reference: u32,
}

fn unknowns(vars: &[Fmi3Variable], keep: impl Fn(&Fmi3Variable) -> bool) -> Vec<Unknown> {
    vars.iter()
        .filter(|v| keep(v))
        .map(|v| Unknown {
            value_reference: v.vr,
        })
        .collect()
}

/// The start values of `v` as the attribute text: one value for a scalar, the elements'
/// values separated by spaces for an array.
fn start_text(v: &Fmi3Variable) -> Result<Option<String>, DescriptionError> {
    let one = |s: &Start| -> Result<Option<String>, DescriptionError> {
        Ok(match *s {
            Start::None => None,
            Start::Real(x) => Some(real(x, || format!("start of {}", v.name))?),
            Start::Integer(i) => Some(i.to_string()),
            Start::Boolean(b) => Some(b.to_string()),
        })
    };
    if v.dims.is_empty() {
        return one(&v.row.start);
    }
    let mut parts = Vec::with_capacity(v.starts.len());
    for s in &v.starts {
        match one(s)? {
            Some(text) => parts.push(text),
            None => return Ok(None),
        }
    }
    Ok(Some(parts.join(" ")))
}

fn variable(v: &Fmi3Variable) -> Result<Var, DescriptionError> {
    let row = &v.row;
    let independent = v.role == Role::Time;
    let local = matches!(v.role, Role::EventIndicator(_));
    let common = Common {
        name: v.name.clone(),
        value_reference: v.vr,
        description: fmi3_wording(row.description),
        causality: Layout::causality(v),
        variability: match row.variability {
            Variability::Fixed => "fixed",
            Variability::Tunable => "tunable",
            Variability::Continuous => "continuous",
            Variability::Discrete => "discrete",
        },
        initial: if independent || local {
            None
        } else {
            row.initial.map(|i| match i {
                Initial::Exact => "exact",
                Initial::Calculated => "calculated",
            })
        },
    };
    let dimensions: Vec<Dimension> = v.dims.iter().map(|&start| Dimension { start }).collect();
    let bounded = row.causality == Causality::Parameter;
    let inclusive = |b: Bound| match b {
        Bound::Inclusive(x) if bounded => Some(x),
        _ => None,
    };
    let start = start_text(v)?;
    Ok(match row.ty {
        VarType::Real => {
            let bound = |b: Bound, which: &str| {
                inclusive(b)
                    .map(|x| real(x, || format!("{which} of {}", v.name)))
                    .transpose()
            };
            Var::Float64(Float64 {
                common,
                unit: row.unit,
                display_unit: row.display_unit,
                min: bound(row.range.min, "min")?,
                max: bound(row.range.max, "max")?,
                start,
                derivative: row.derivative_of,
                dimensions,
            })
        }
        VarType::Integer => {
            let bound = |b: Bound| {
                inclusive(b)
                    .map(|x| super::integer_bound(row.name, x).map(|i| i.to_string()))
                    .transpose()
            };
            Var::Int32(Int32 {
                common,
                min: bound(row.range.min)?,
                max: bound(row.range.max)?,
                start,
                dimensions,
            })
        }
        VarType::Boolean => Var::Boolean(Boolean {
            common,
            start,
            dimensions,
        }),
    })
}

impl<'a> Document<'a> {
    fn build(info: &'a ModelInfo, layout: &Layout) -> Result<Self, DescriptionError> {
        let (start, stop, step) = info.default_experiment;
        let vars = &layout.variables;
        let variables = vars.iter().map(variable).collect::<Result<Vec<_>, _>>()?;
        let mut rows: Vec<_> = info.variables.to_vec();
        rows.extend(vars.iter().filter(|v| v.role == Role::Time).map(|v| v.row));
        let is_table = |v: &Fmi3Variable| matches!(v.role, Role::Table { .. });
        Ok(Document {
            fmi_version: "3.0",
            model_name: info.identifier,
            instantiation_token: info.guid(),
            description: info.description,
            generation_tool: GENERATION_TOOL,
            variable_naming_convention: "flat",
            model_exchange: info.provides_model_exchange().then_some(ModelExchange {
                model_identifier: info.identifier,
                needs_execution_tool: false,
                can_be_instantiated_only_once_per_process: false,
                can_get_and_set_fmu_state: true,
                can_serialize_fmu_state: true,
                // The Jacobian of the state derivatives, as in FMI 2.0.
                provides_directional_derivatives: info.provides_directional_derivative(),
                provides_adjoint_derivatives: false,
                provides_per_element_dependencies: false,
                needs_completed_integrator_step: false,
                provides_evaluate_discrete_states: false,
            }),
            co_simulation: CoSimulation {
                model_identifier: info.identifier,
                needs_execution_tool: false,
                can_be_instantiated_only_once_per_process: false,
                can_get_and_set_fmu_state: true,
                can_serialize_fmu_state: true,
                provides_directional_derivatives: false,
                provides_adjoint_derivatives: false,
                provides_per_element_dependencies: false,
                can_handle_variable_communication_step_size: true,
                max_output_derivative_order: 0,
                provides_intermediate_update: false,
                might_return_early_from_do_step: false,
                can_return_early_after_intermediate_update: false,
                has_event_mode: false,
                provides_evaluate_discrete_states: false,
            },
            unit_definitions: unit_definitions(&rows)?,
            log_categories: Fmi3LogCategories {
                categories: super::log_categories()
                    .categories
                    .iter()
                    .map(|c| Fmi3Category {
                        name: c.name,
                        description: fmi3_wording(c.description),
                    })
                    .collect(),
            },
            default_experiment: super::default_experiment(start, stop, step)?,
            model_variables: ModelVariables { variables },
            model_structure: ModelStructure {
                outputs: unknowns(vars, |v| {
                    is_table(v) && v.row.causality == Causality::Output
                }),
                derivatives: unknowns(vars, |v| is_table(v) && v.row.derivative_of.is_some()),
                initial_unknowns: unknowns(vars, |v| {
                    is_table(v)
                        && match v.row.causality {
                            Causality::Output => v.row.initial == Some(Initial::Calculated),
                            Causality::CalculatedParameter => true,
                            Causality::Parameter | Causality::Input => false,
                        }
                }),
                event_indicators: unknowns(vars, |v| matches!(v.role, Role::EventIndicator(_))),
            },
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rendering_is_reproducible_and_has_the_arrays() {
        let a = render(&crate::gear::GEAR_INFO).unwrap();
        assert_eq!(a, render(&crate::gear::GEAR_INFO).unwrap());
        assert!(a.contains("fmiVersion=\"3.0\""));
        assert!(a.contains(&format!(
            "instantiationToken=\"{}\"",
            crate::gear::GEAR_INFO.guid()
        )));
        assert!(a.contains("<Float64 name=\"poincare_delta13\" valueReference=\"1001\""));
        assert!(a.contains("<Dimension start=\"128\"/>"));
        assert!(a.contains("<EventIndicator valueReference="));
        assert!(a.ends_with("</fmiModelDescription>\n"));
    }
}
