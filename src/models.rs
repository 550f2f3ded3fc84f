//! The registry of the models this library provides: what the FMI layer and the packager
//! see of them. Adding a model is one entry in [`MODELS`].
#![forbid(unsafe_code)]

use crate::slave::Slave;
use crate::variables::ModelInfo;

/// One model: its description and how to make a slave of it.
#[derive(Debug, Clone, Copy)]
pub struct ModelEntry {
    /// The model description (identifier, variable table, default experiment).
    pub info: &'static ModelInfo,
    /// A fresh slave with the start values.
    pub new: fn() -> Box<dyn Slave>,
    /// Where the committed `modelDescription.xml` lives, relative to the repository root.
    pub description_path: &'static str,
    /// The "equations in brief" section of the FMU's `documentation/index.html` (HTML), if
    /// one is written for the model.
    pub equations: Option<&'static str>,
    /// The account of the model (equations, parameters, ports, numerics; Markdown), shipped
    /// in its FMU as `documentation/model.md`.
    pub document: &'static str,
}

/// The account of CombiningGear and of its validation model SpurGearPair.
const GEAR_DOCUMENT: &str = include_str!("../modelDescription/documentation/model.md");

/// Every model of the library; the first is the FMU this crate is named after.
pub static MODELS: &[ModelEntry] = &[
    ModelEntry {
        info: &crate::gear::GEAR_INFO,
        new: || Box::new(crate::gear::GearSlave::new()),
        description_path: "modelDescription/modelDescription.xml",
        equations: Some(include_str!("doc/CombiningGear-equations.html")),
        document: GEAR_DOCUMENT,
    },
    ModelEntry {
        info: &crate::spur::SPUR_INFO,
        new: || Box::new(crate::spur::SpurSlave::new()),
        description_path: "modelDescription/SpurGearPair/modelDescription.xml",
        equations: None,
        document: GEAR_DOCUMENT,
    },
    ModelEntry {
        info: &crate::partners::motor::MOTOR_INFO,
        new: || Box::new(crate::partners::motor::MotorSlave::new()),
        description_path: "modelDescription/Motor/modelDescription.xml",
        equations: Some(include_str!("doc/Motor-equations.html")),
        document: include_str!("../modelDescription/Motor/documentation/model.md"),
    },
    ModelEntry {
        info: &crate::partners::load::LOAD_INFO,
        new: || Box::new(crate::partners::load::LoadSlave::new()),
        description_path: "modelDescription/Load/modelDescription.xml",
        equations: Some(include_str!("doc/Load-equations.html")),
        document: include_str!("../modelDescription/Load/documentation/model.md"),
    },
    ModelEntry {
        info: &crate::partners::shaft::SHAFT_INFO,
        new: || Box::new(crate::partners::shaft::ShaftSlave::new()),
        description_path: "modelDescription/Shaft/modelDescription.xml",
        equations: Some(include_str!("doc/Shaft-equations.html")),
        document: include_str!("../modelDescription/Shaft/documentation/model.md"),
    },
];

/// The model whose instantiation token is `guid`.
pub fn by_guid(guid: &str) -> Option<&'static ModelEntry> {
    MODELS.iter().find(|m| m.info.guid() == guid)
}

/// The model named `identifier`.
pub fn by_identifier(identifier: &str) -> Option<&'static ModelEntry> {
    MODELS.iter().find(|m| m.info.identifier == identifier)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn identifiers_and_tokens_are_unique_and_slaves_are_of_their_model() {
        for (i, a) in MODELS.iter().enumerate() {
            assert_eq!((a.new)().info().identifier, a.info.identifier);
            for b in &MODELS[i + 1..] {
                assert_ne!(a.info.identifier, b.info.identifier);
                assert_ne!(a.info.guid(), b.info.guid());
                assert_ne!(a.description_path, b.description_path);
            }
        }
    }

    #[test]
    fn a_model_declares_model_exchange_exactly_when_its_slave_provides_it() {
        for m in MODELS {
            let id = m.info.identifier;
            let slave = (m.new)();
            assert_eq!(
                slave.model_exchange().is_some(),
                m.info.provides_model_exchange(),
                "{id}: the slave's Model Exchange side and ModelInfo::model_exchange"
            );
            // States and event indicators mean nothing without Model Exchange.
            if !m.info.provides_model_exchange() {
                assert_eq!(m.info.states().count(), 0, "{id}");
                assert!(m.info.event_indicators.is_empty(), "{id}");
            }
            assert_eq!(
                m.info.provides_directional_derivative(),
                m.info.provides_model_exchange() && m.info.states().count() > 0,
                "{id}"
            );
        }
        let me: Vec<&str> = MODELS
            .iter()
            .filter(|m| m.info.provides_model_exchange())
            .map(|m| m.info.identifier)
            .collect();
        assert_eq!(
            me,
            ["CombiningGear", "SpurGearPair", "Motor", "Load", "Shaft"]
        );
    }

    #[test]
    fn the_equations_name_only_variables_of_their_model() {
        for m in MODELS {
            let Some(html) = m.equations else { continue };
            for (i, code) in html.split("<code>").enumerate().skip(1) {
                let text = &code[..code.find("</code>").expect("closed <code>")];
                let name = text.split_whitespace().next().unwrap_or("");
                assert!(
                    m.info.by_name(name).is_some(),
                    "{}: <code> {i} names {name:?}, not a variable",
                    m.info.identifier
                );
            }
        }
    }
}
