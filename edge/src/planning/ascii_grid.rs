//! The ASCII grid of `wayfinder-edge plan --grid FILE` (issue 4): `#`
//! blocked, `.` free, `S` start, `G` goal; one row per line, the first line
//! is the top row (largest y); x is the column from the left, y the row from
//! the bottom; cell size 1, 8-connected, diagonal cost sqrt 2, no corner
//! cutting, no inflation. Planned with the same D* Lite as the wearable.

use serde::Serialize;

use super::cost::Cost;
use super::dstar_lite::{DStarLite, DenseWeights};

/// A parsed grid.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct AsciiGrid {
    /// Weights (0 blocked, 1 free), row 0 at the bottom.
    pub weights: DenseWeights,
    /// Start cell (x, y).
    pub start: (usize, usize),
    /// Goal cell (x, y).
    pub goal: (usize, usize),
}

/// What is wrong with a grid file.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum GridError {
    /// No rows.
    #[error("the grid is empty")]
    Empty,
    /// A row of a different length.
    #[error(
        "line {line}: {found} cells, but the first row has {expected} (rows must be equally long)"
    )]
    Ragged {
        /// 1-based line number.
        line: usize,
        /// Cells on that line.
        found: usize,
        /// Cells on the first line.
        expected: usize,
    },
    /// A character that is not `#.SG`.
    #[error("line {line}, column {column}: unexpected {ch:?} (use '#', '.', 'S' or 'G')")]
    BadChar {
        /// 1-based line number.
        line: usize,
        /// 1-based column.
        column: usize,
        /// The character.
        ch: char,
    },
    /// Not exactly one start or goal.
    #[error("the grid has {count} '{what}' cells; it needs exactly one")]
    Count {
        /// `S` or `G`.
        what: char,
        /// How many were found.
        count: usize,
    },
}

/// The planner's answer, as printed.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct GridPlan {
    /// Path cost, or null when the goal cannot be reached.
    pub cost: Option<f64>,
    /// Cells `[x, y]` from start to goal (empty when unreachable).
    pub path: Vec<[usize; 2]>,
}

impl AsciiGrid {
    /// Parses a grid (trailing blank lines and `\r` are ignored).
    pub fn parse(text: &str) -> Result<AsciiGrid, GridError> {
        let mut lines: Vec<&str> = text.lines().map(|l| l.trim_end_matches('\r')).collect();
        while lines.last().is_some_and(|l| l.is_empty()) {
            lines.pop();
        }
        if lines.is_empty() || lines[0].is_empty() {
            return Err(GridError::Empty);
        }
        let width = lines[0].chars().count();
        let height = lines.len();
        let mut weights = DenseWeights::filled(width, height, 1);
        let (mut starts, mut goals) = (Vec::new(), Vec::new());
        for (l, line) in lines.iter().enumerate() {
            let found = line.chars().count();
            if found != width {
                return Err(GridError::Ragged {
                    line: l + 1,
                    found,
                    expected: width,
                });
            }
            let y = height - 1 - l;
            for (x, ch) in line.chars().enumerate() {
                match ch {
                    '#' => weights.set(x, y, 0),
                    '.' => {}
                    'S' => starts.push((x, y)),
                    'G' => goals.push((x, y)),
                    _ => {
                        return Err(GridError::BadChar {
                            line: l + 1,
                            column: x + 1,
                            ch,
                        });
                    }
                }
            }
        }
        for (what, cells) in [('S', &starts), ('G', &goals)] {
            if cells.len() != 1 {
                return Err(GridError::Count {
                    what,
                    count: cells.len(),
                });
            }
        }
        Ok(AsciiGrid {
            weights,
            start: starts[0],
            goal: goals[0],
        })
    }

    /// Plans from S to G with D* Lite.
    pub fn plan(&self) -> GridPlan {
        let mut d = DStarLite::new(self.weights.width, self.weights.height);
        let mut path = Vec::new();
        let cost = d
            .reset(self.start, self.goal)
            .ok()
            .and_then(|_| d.compute(&self.weights).ok())
            .and_then(|_| d.path_into(&self.weights, &mut path));
        GridPlan {
            cost: cost.map(Cost::to_f64),
            path: path.iter().map(|&(x, y)| [x, y]).collect(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rows_read_top_down_and_y_counts_from_the_bottom() {
        let g = AsciiGrid::parse("..G\n.#.\nS..\n").expect("valid");
        assert_eq!(g.start, (0, 0));
        assert_eq!(g.goal, (2, 2));
        assert_eq!(g.weights.cells[4], 0); // (1, 1)
        let p = g.plan();
        // Around the block: the diagonal through it is not allowed, and
        // neither is cutting its corners: 4 straight steps.
        assert_eq!(p.cost, Some(4.0));
        assert_eq!(p.path.first(), Some(&[0, 0]));
        assert_eq!(p.path.last(), Some(&[2, 2]));
        assert_eq!(p.path.len(), 5);
    }

    #[test]
    fn diagonals_cost_sqrt_two() {
        let p = AsciiGrid::parse("...G\n....\nS...").expect("valid").plan();
        let expected = 1.0 + 2.0 * std::f64::consts::SQRT_2;
        assert!((p.cost.expect("reachable") - expected).abs() < 1e-12);
        assert_eq!(p.path.len(), 4);
    }

    #[test]
    fn unreachable_goal_is_null_with_an_empty_path() {
        let p = AsciiGrid::parse("S#G").expect("valid").plan();
        assert_eq!(p.cost, None);
        assert!(p.path.is_empty());
        assert_eq!(
            serde_json::to_string(&p).expect("serialises"),
            r#"{"cost":null,"path":[]}"#
        );
    }

    #[test]
    fn bad_grids_say_what_is_wrong() {
        assert_eq!(AsciiGrid::parse("\n\n"), Err(GridError::Empty));
        assert_eq!(
            AsciiGrid::parse("S..\n..\n..G"),
            Err(GridError::Ragged {
                line: 2,
                found: 2,
                expected: 3
            })
        );
        assert_eq!(
            AsciiGrid::parse("S.x\n..G").map(|_| ()),
            Err(GridError::BadChar {
                line: 1,
                column: 3,
                ch: 'x'
            })
        );
        assert_eq!(
            AsciiGrid::parse("S.S\n..G").map(|_| ()),
            Err(GridError::Count {
                what: 'S',
                count: 2
            })
        );
        assert_eq!(
            AsciiGrid::parse("S..\n...").map(|_| ()),
            Err(GridError::Count {
                what: 'G',
                count: 0
            })
        );
        let msg = AsciiGrid::parse("S.x\n..G").expect_err("bad").to_string();
        assert!(msg.contains("line 1, column 3"), "{msg}");
    }
}
