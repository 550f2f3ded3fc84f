//! The FMI 3.0 view of a model's variable table: the same rows, with each family of
//! numbered rows (`poincare_delta13[k]`, `monodromy[i,j]`, `member_value[k,j]`, …) one array
//! variable, plus the two kinds of variable FMI 3.0 wants declared that FMI 2.0 does not:
//! the independent variable `time` and one variable per event indicator.
//!
//! A family becomes an array when its rows are consecutive in the table with consecutive
//! value references, its indices fill the whole grid 1…n₁ (× 1…n₂) in row-major order, and
//! every row has the same type, causality, variability, initial, unit, range and
//! description. Element k (0-based, flattened row-major) of the array is the row with value
//! reference `vr + k`, and the array's value reference is that of its first element, so
//! an FMI 3.0 get or set of an array is the FMI 2.0 get or set of its elements. Families
//! whose rows differ (the `state[k]`, each with its own description, and the Model Exchange
//! states among them) stay scalars under their FMI 2.0 names. An array takes the family's
//! base name, or, where a scalar of the table already has that name (the Boolean parameter
//! `monodromy` beside the matrix `monodromy[i,j]`), the base name with `_matrix` (two
//! indices) or `_array` appended: `monodromy_matrix`. The view is computed from the
//! table alone: the rendered `modelDescription.xml` and the C boundary use the same one.
#![forbid(unsafe_code)]

use crate::variables::{real_output, Causality, ModelInfo, Start, VarType, Variable};

/// What an FMI 3.0 variable reads.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Role {
    /// Rows of the table: `count` rows from value reference `first` on.
    Table {
        /// Value reference of the first element.
        first: u32,
        /// Number of elements (1 for a scalar).
        count: usize,
    },
    /// The independent variable, the instance's time `[s]`.
    Time,
    /// Event indicator number `i` (0-based) of Model Exchange.
    EventIndicator(usize),
}

/// One variable of the FMI 3.0 model description.
#[derive(Debug, Clone, PartialEq)]
pub struct Fmi3Variable {
    /// Value reference.
    pub vr: u32,
    /// Name (an array takes the family's base name).
    pub name: String,
    /// The row the variable's attributes come from (the first element of an array).
    pub row: Variable,
    /// Array dimensions (empty for a scalar).
    pub dims: Vec<usize>,
    /// What it reads.
    pub role: Role,
    /// For an array, the start values of the elements in order (empty otherwise).
    pub starts: Vec<Start>,
}

impl Fmi3Variable {
    /// Number of values a get or set of this variable moves.
    pub fn len(&self) -> usize {
        match self.role {
            Role::Table { count, .. } => count,
            Role::Time | Role::EventIndicator(_) => 1,
        }
    }

    /// Whether it moves no value (never: every variable has at least one element).
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// The FMI base type.
    pub fn ty(&self) -> VarType {
        self.row.ty
    }

    /// The FMI 3.0 type name (`Float64`, `Int32`, `Boolean`).
    pub fn type_name(&self) -> &'static str {
        type_name(self.row.ty)
    }
}

/// The FMI 3.0 name of a base type.
pub fn type_name(ty: VarType) -> &'static str {
    match ty {
        VarType::Real => "Float64",
        VarType::Integer => "Int32",
        VarType::Boolean => "Boolean",
    }
}

/// The FMI 3.0 variables of one model, in ascending value references.
#[derive(Debug, Clone, PartialEq)]
pub struct Layout {
    /// The variables.
    pub variables: Vec<Fmi3Variable>,
    /// Value reference of `time`.
    pub time_vr: u32,
    /// Value reference of the first event indicator (the others follow).
    pub event_indicator_base: u32,
}

/// `name` as `(base, indices)` when it is `base[i]` or `base[i,j,…]` with 1-based indices.
fn family_of(name: &str) -> Option<(&str, Vec<usize>)> {
    let inner = name.strip_suffix(']')?;
    let open = inner.rfind('[')?;
    let base = &inner[..open];
    if base.is_empty() || base.contains(['[', ']', '(', ')']) {
        return None;
    }
    let indices = inner[open + 1..]
        .split(',')
        .map(|s| s.parse::<usize>().ok().filter(|&i| i >= 1))
        .collect::<Option<Vec<_>>>()?;
    Some((base, indices))
}

/// Whether two rows may be elements of one array.
fn same_kind(a: &Variable, b: &Variable) -> bool {
    a.ty == b.ty
        && a.causality == b.causality
        && a.variability == b.variability
        && a.initial == b.initial
        && a.unit == b.unit
        && a.display_unit == b.display_unit
        && a.range == b.range
        && a.description == b.description
        && a.derivative_of.is_none()
        && b.derivative_of.is_none()
        && std::mem::discriminant(&a.start) == std::mem::discriminant(&b.start)
}

/// The 1-based row-major indices of flattened element `k` of an array of `dims`.
fn indices_of(mut k: usize, dims: &[usize]) -> Vec<usize> {
    let mut out = vec![0; dims.len()];
    for (slot, &d) in out.iter_mut().zip(dims).rev() {
        *slot = k % d + 1;
        k /= d;
    }
    out
}

impl Layout {
    /// The FMI 3.0 view of `info`'s table.
    pub fn of(info: &ModelInfo) -> Layout {
        let rows = info.variables;
        let is_state = |v: &Variable| rows.iter().any(|d| d.derivative_of == Some(v.vr));
        let max_vr = rows.iter().map(|v| v.vr).max().unwrap_or(0);
        let time_vr = if rows.iter().any(|v| v.vr == 0) {
            max_vr + 1
        } else {
            0
        };
        let event_indicator_base = (max_vr.max(time_vr) / 1000 + 1) * 1000 + 1;
        let mut variables = Vec::with_capacity(rows.len() + 8);
        variables.push(Fmi3Variable {
            vr: time_vr,
            name: "time".into(),
            row: Variable {
                vr: time_vr,
                ..real_output("time", None, Some("s"), "Simulation time")
            },
            dims: Vec::new(),
            role: Role::Time,
            starts: Vec::new(),
        });
        let mut i = 0;
        while i < rows.len() {
            let first = &rows[i];
            let family = family_of(first.name).filter(|_| !is_state(first));
            let mut end = i + 1;
            if let Some((base, ref idx)) = family {
                while end < rows.len() {
                    let r = &rows[end];
                    let fits = r.vr == first.vr + (end - i) as u32
                        && same_kind(first, r)
                        && !is_state(r)
                        && family_of(r.name)
                            .is_some_and(|(b, ix)| b == base && ix.len() == idx.len());
                    if !fits {
                        break;
                    }
                    end += 1;
                }
            }
            let run = &rows[i..end];
            let dims = family.as_ref().map(|(_, idx)| {
                let mut dims = vec![0; idx.len()];
                for r in run {
                    if let Some((_, ix)) = family_of(r.name) {
                        for (d, x) in dims.iter_mut().zip(ix) {
                            *d = (*d).max(x);
                        }
                    }
                }
                dims
            });
            let grid = dims.as_ref().is_some_and(|dims| {
                run.len() >= 2
                    && dims.iter().product::<usize>() == run.len()
                    && run.iter().enumerate().all(|(k, r)| {
                        family_of(r.name).is_some_and(|(_, ix)| ix == indices_of(k, dims))
                    })
            });
            match (family, dims) {
                (Some((base, _)), Some(dims)) if grid => {
                    let name = if info.by_name(base).is_some() {
                        format!(
                            "{base}_{}",
                            if dims.len() == 2 { "matrix" } else { "array" }
                        )
                    } else {
                        base.to_owned()
                    };
                    variables.push(Fmi3Variable {
                        vr: first.vr,
                        name,
                        row: *first,
                        dims,
                        role: Role::Table {
                            first: first.vr,
                            count: run.len(),
                        },
                        starts: run.iter().map(|r| r.start).collect(),
                    });
                    i = end;
                }
                _ => {
                    variables.push(Fmi3Variable {
                        vr: first.vr,
                        name: first.name.to_owned(),
                        row: *first,
                        dims: Vec::new(),
                        role: Role::Table {
                            first: first.vr,
                            count: 1,
                        },
                        starts: Vec::new(),
                    });
                    i += 1;
                }
            }
        }
        for (k, what) in info.event_indicators.iter().enumerate() {
            let vr = event_indicator_base + k as u32;
            let name = format!("event_indicator[{}]", k + 1);
            variables.push(Fmi3Variable {
                vr,
                name,
                row: Variable {
                    vr,
                    ..real_output("", None, None, what)
                },
                dims: Vec::new(),
                role: Role::EventIndicator(k),
                starts: Vec::new(),
            });
        }
        variables.sort_by_key(|v| v.vr);
        Layout {
            variables,
            time_vr,
            event_indicator_base,
        }
    }

    /// The variable with value reference `vr`, if any.
    pub fn get(&self, vr: u32) -> Option<&Fmi3Variable> {
        let i = self.variables.binary_search_by_key(&vr, |v| v.vr).ok()?;
        Some(&self.variables[i])
    }

    /// The causality attribute of `v` in FMI 3.0.
    pub fn causality(v: &Fmi3Variable) -> &'static str {
        match v.role {
            Role::Time => "independent",
            Role::EventIndicator(_) => "local",
            Role::Table { .. } => match v.row.causality {
                Causality::Parameter => "parameter",
                Causality::CalculatedParameter => "calculatedParameter",
                Causality::Input => "input",
                Causality::Output => "output",
            },
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn families_parse() {
        assert_eq!(
            family_of("monodromy[3,14]"),
            Some(("monodromy", vec![3, 14]))
        );
        assert_eq!(family_of("poincare_x[1]"), Some(("poincare_x", vec![1])));
        assert_eq!(family_of("der(state[1])"), None);
        assert_eq!(family_of("state[0]"), None);
        assert_eq!(family_of("omega"), None);
        assert_eq!(indices_of(0, &[22, 22]), vec![1, 1]);
        assert_eq!(indices_of(23, &[22, 22]), vec![2, 2]);
        assert_eq!(indices_of(5, &[64, 4]), vec![2, 2]);
    }

    #[test]
    fn the_gear_recorder_monodromy_and_members_are_arrays() {
        let layout = Layout::of(&crate::gear::GEAR_INFO);
        let by = |n: &str| layout.variables.iter().find(|v| v.name == n).cloned();
        let rec = by("poincare_delta13").expect("recorder array");
        assert_eq!(rec.dims, vec![128]);
        let mono = by("monodromy_matrix").expect("monodromy array");
        assert_eq!(by("monodromy").map(|v| v.dims.len()), Some(0));
        assert_eq!(mono.dims, vec![22, 22]);
        assert_eq!(mono.vr, 10101);
        assert_eq!(by("member_value").expect("member values").dims, vec![64, 4]);
        assert_eq!(
            by("ensemble_poincare_delta23_rate")
                .expect("member recorder")
                .dims,
            vec![64, 16]
        );
        // The states keep their scalar names: each has its own description, and some are
        // continuous states of Model Exchange.
        assert!(by("state[1]").is_some() && by("state").is_none());
        assert!(by("der(state[1])").is_some());
        // Every row of the table is an element of exactly one variable.
        let covered: usize = layout
            .variables
            .iter()
            .filter(|v| matches!(v.role, Role::Table { .. }))
            .map(Fmi3Variable::len)
            .sum();
        assert_eq!(covered, crate::gear::GEAR_INFO.variables.len());
        assert_eq!(layout.get(0).map(|v| v.name.as_str()), Some("time"));
        let ei: Vec<_> = layout
            .variables
            .iter()
            .filter(|v| matches!(v.role, Role::EventIndicator(_)))
            .collect();
        assert_eq!(ei.len(), 4);
        assert!(ei.iter().all(|v| v.vr > 10722));
    }
}
