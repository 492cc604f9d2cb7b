//! The `[[polytopes]]` section: groups of rows on named states whose
//! coefficients and offsets are given per stage at run time.

use crate::error::SpecError;
use crate::spec::file::PolytopeSpec;
use crate::spec::problem::{PolytopeGroup, RowTemplate, Softness, StageSet, Value, Var};

use super::Source;
use super::boxes::names_of;
use super::model::Variables;

/// Most rows of one polytope group per stage.
pub(super) const MAX_POLYTOPE_ROWS: usize = 100;

impl Source<'_> {
    pub(super) fn polytopes(
        &self,
        specs: &[PolytopeSpec],
        vars: &Variables,
    ) -> Result<(Vec<RowTemplate>, Vec<PolytopeGroup>), SpecError> {
        let mut rows = Vec::new();
        let mut groups = Vec::new();
        for (index, spec) in specs.iter().enumerate() {
            let field = format!("polytopes[{index}]");
            let soft = self.softness(&field, spec.soft.as_ref())?;
            let count = *spec.rows.get_ref();
            if !(1..=MAX_POLYTOPE_ROWS).contains(&count) {
                return Err(self.error_at(
                    format!("{field}.rows"),
                    spec.rows.span(),
                    format!("expected 1 to {MAX_POLYTOPE_ROWS} rows per stage, found {count}"),
                ));
            }
            let on = format!("{field}.on");
            let (names, listed) = names_of(spec.on.get_ref());
            let mut states = Vec::new();
            for (var, name) in self.targets(&on, &names, listed, spec.on.span(), vars)? {
                let Var::State(i) = var else {
                    return Err(self.error_at(
                        on,
                        spec.on.span(),
                        format!(
                            "expected states (polytope rows act on x(1..T)), \
                             `{name}` is an {}",
                            vars.input_word
                        ),
                    ));
                };
                states.push(i);
            }
            let group = groups.len();
            rows.extend((0..count).map(|row| polytope_row(group, row, &states, soft)));
            groups.push(PolytopeGroup {
                states,
                rows: count,
                soft,
            });
        }
        Ok((rows, groups))
    }
}

/// Row `row` of polytope group `group`: coefficients and offset given per stage at run time.
pub(super) fn polytope_row(
    group: usize,
    row: usize,
    states: &[usize],
    soft: Option<Softness>,
) -> RowTemplate {
    let terms = states
        .iter()
        .enumerate()
        .map(|(col, &i)| {
            let coefficient = Value::Polytope {
                group,
                row,
                col: Some(col),
            };
            (Var::State(i), coefficient)
        })
        .collect();
    RowTemplate {
        terms,
        rhs: Value::Polytope {
            group,
            row,
            col: None,
        },
        soft,
        label: format!("polytope {group} row {row}"),
        stages: StageSet::States,
    }
}
