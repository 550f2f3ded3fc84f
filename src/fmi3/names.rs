//! FMI 3.0 wording for the messages of the interface-neutral layers: they name the FMI 2.0
//! functions and states they were written for (`fmi2DoStep: …`, `in state StepComplete`),
//! which an FMI 3.0 instance reports under the names of its own standard.
#![forbid(unsafe_code)]

/// FMI 2.0 names and what FMI 3.0 calls the same thing; a name that is a prefix of another
/// comes after it (the longest match is taken).
const RENAMES: &[(&str, &str)] = &[
    ("fmi2SetupExperiment", "fmi3EnterInitializationMode"),
    ("fmi2EnterInitializationMode", "fmi3EnterInitializationMode"),
    ("fmi2ExitInitializationMode", "fmi3ExitInitializationMode"),
    ("fmi2Terminate", "fmi3Terminate"),
    ("fmi2Reset", "fmi3Reset"),
    ("fmi2GetRealOutputDerivatives", "fmi3GetOutputDerivatives"),
    ("fmi2GetReal", "fmi3GetFloat64"),
    ("fmi2SetReal", "fmi3SetFloat64"),
    ("fmi2GetInteger", "fmi3GetInt32"),
    ("fmi2SetInteger", "fmi3SetInt32"),
    ("fmi2GetBoolean", "fmi3GetBoolean"),
    ("fmi2SetBoolean", "fmi3SetBoolean"),
    ("fmi2GetString", "fmi3GetString"),
    ("fmi2SetString", "fmi3SetString"),
    ("fmi2GetFMUstate", "fmi3GetFMUState"),
    ("fmi2SetFMUstate", "fmi3SetFMUState"),
    ("fmi2FreeFMUstate", "fmi3FreeFMUState"),
    ("fmi2SerializedFMUstateSize", "fmi3SerializedFMUStateSize"),
    ("fmi2SerializeFMUstate", "fmi3SerializeFMUState"),
    ("fmi2DeSerializeFMUstate", "fmi3DeserializeFMUState"),
    (
        "fmi2GetDirectionalDerivative",
        "fmi3GetDirectionalDerivative",
    ),
    ("fmi2DoStep", "fmi3DoStep"),
    ("fmi2EnterEventMode", "fmi3EnterEventMode"),
    ("fmi2NewDiscreteStates", "fmi3UpdateDiscreteStates"),
    ("fmi2EnterContinuousTimeMode", "fmi3EnterContinuousTimeMode"),
    ("fmi2CompletedIntegratorStep", "fmi3CompletedIntegratorStep"),
    ("fmi2SetTime", "fmi3SetTime"),
    ("fmi2SetContinuousStates", "fmi3SetContinuousStates"),
    ("fmi2GetContinuousStates", "fmi3GetContinuousStates"),
    ("fmi2GetDerivatives", "fmi3GetContinuousStateDerivatives"),
    ("fmi2GetEventIndicators", "fmi3GetEventIndicators"),
    (
        "fmi2GetNominalsOfContinuousStates",
        "fmi3GetNominalsOfContinuousStates",
    ),
    ("fmi2Warning", "fmi3Warning"),
    ("fmi2Error", "fmi3Error"),
    ("fmi2OK", "fmi3OK"),
];

/// Other words of the messages: the states, the count and directional-derivative arguments,
/// the model structure and the capability flag.
const WORDS: &[(&str, &str)] = &[
    ("state StepComplete", "state StepMode"),
    ("state StepFailed", "state StepDiscarded"),
    (": nx = ", ": nContinuousStates = "),
    (": ni = ", ": nEventIndicators = "),
    ("vUnknown_ref", "unknowns"),
    ("vKnown_ref", "knowns"),
    ("dvKnown", "seed"),
    ("dvUnknown", "sensitivity"),
    (
        "<ModelStructure><Derivatives>",
        "<ModelStructure><ContinuousStateDerivative>",
    ),
    (
        "providesDirectionalDerivative is",
        "providesDirectionalDerivatives is",
    ),
];

/// `message` with every FMI 2.0 function, status and state name it contains replaced by
/// its FMI 3.0 counterpart.
pub fn fmi3_wording(message: &str) -> String {
    let mut out = String::with_capacity(message.len() + 16);
    let mut rest = message;
    while let Some(at) = rest.find("fmi2") {
        out.push_str(&rest[..at]);
        let tail = &rest[at..];
        let best = RENAMES
            .iter()
            .filter(|(from, _)| {
                tail.starts_with(from)
                    && !tail[from.len()..].starts_with(|c: char| c.is_ascii_alphanumeric())
            })
            .max_by_key(|(from, _)| from.len());
        match best {
            Some((from, to)) => {
                out.push_str(to);
                rest = &tail[from.len()..];
            }
            None => {
                out.push_str("fmi2");
                rest = &tail[4..];
            }
        }
    }
    out.push_str(rest);
    for (from, to) in WORDS {
        if out.contains(from) {
            out = out.replace(from, to);
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fmi2_names_become_fmi3_names() {
        assert_eq!(
            fmi3_wording(
                "fmi2DoStep: currentCommunicationPoint = 1 s is not where the last step ended"
            ),
            "fmi3DoStep: currentCommunicationPoint = 1 s is not where the last step ended"
        );
        assert_eq!(
            fmi3_wording("Illegal call sequence: fmi2SetReal is not allowed in state StepComplete"),
            "Illegal call sequence: fmi3SetFloat64 is not allowed in state StepMode"
        );
        assert_eq!(
            fmi3_wording("fmi2GetRealOutputDerivatives and fmi2GetReal; fmi2Foo"),
            "fmi3GetOutputDerivatives and fmi3GetFloat64; fmi2Foo"
        );
        assert_eq!(
            fmi3_wording("fmi2SetContinuousStates: nx = 24, but"),
            "fmi3SetContinuousStates: nContinuousStates = 24, but"
        );
        assert_eq!(
            fmi3_wording(
                "fmi2GetDirectionalDerivative: vKnown_ref[0] = 5 (xi) is neither a continuous state nor a Real input"
            ),
            "fmi3GetDirectionalDerivative: knowns[0] = 5 (xi) is neither a continuous state nor a Real input"
        );
        assert_eq!(
            fmi3_wording("fmi2GetDirectionalDerivative is not provided by this FMU: providesDirectionalDerivative is false"),
            "fmi3GetDirectionalDerivative is not provided by this FMU: providesDirectionalDerivatives is false"
        );
        assert_eq!(
            fmi3_wording("m1 = -1 is out of range: allowed (0, inf)"),
            "m1 = -1 is out of range: allowed (0, inf)"
        );
    }
}
