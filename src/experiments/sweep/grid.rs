//! The values swept: a [`Grid`] of M × r_min × seed, its numbered [`Combination`]s, and the
//! parsers of the lists and seed ranges a grid is given as.

use serde::{Deserialize, Serialize};

use super::ValueError;

/// The parameters of one job.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Combination {
    /// Position in the grid's enumeration.
    pub index: usize,
    /// M.
    pub irs_elements: usize,
    /// r_min (Gbit/s), as given on the command line.
    pub rate_min_gbps: f64,
    /// Fading seed.
    pub seed: u64,
}

impl Combination {
    /// A key that identifies the combination within its grid.
    pub fn key(&self) -> String {
        format!(
            "M={},r={},s={}",
            self.irs_elements, self.rate_min_gbps, self.seed
        )
    }
}

/// The values swept.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Grid {
    /// World name.
    pub world: String,
    /// M values.
    pub irs_elements: Vec<usize>,
    /// r_min values (Gbit/s).
    pub rate_min_gbps: Vec<f64>,
    /// Seeds.
    pub seeds: Vec<u64>,
    /// Everything else that changes a result (planner and QoS options), e.g.
    /// `obstacles=segments,qos=model`: a results file belongs to one set of options.
    #[serde(default)]
    pub options: String,
}

impl Grid {
    /// All combinations, numbered in enumeration order (M, then r_min, then seed).
    pub fn combinations(&self) -> Vec<Combination> {
        let mut v = Vec::with_capacity(self.len());
        for &m in &self.irs_elements {
            for &r in &self.rate_min_gbps {
                for &s in &self.seeds {
                    v.push(Combination {
                        index: v.len(),
                        irs_elements: m,
                        rate_min_gbps: r,
                        seed: s,
                    });
                }
            }
        }
        v
    }

    /// Number of combinations.
    pub fn len(&self) -> usize {
        self.irs_elements.len() * self.rate_min_gbps.len() * self.seeds.len()
    }

    /// True when the grid has no combination.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// A compact identity of the grid, stored in every result line so that `merge` can tell
    /// which combinations must be present.
    pub fn id(&self) -> String {
        serde_json::to_string(self).expect("a grid serialises")
    }
}

/// Parses a comma-separated list (`0,16,32`) with `parse` for each item.
pub fn parse_list<T>(
    s: &str,
    parse: impl Fn(&str) -> Result<T, String>,
) -> Result<Vec<T>, ValueError> {
    let v: Vec<T> = s
        .split(',')
        .map(|p| parse(p.trim()))
        .collect::<Result<_, _>>()?;
    if v.is_empty() {
        return Err("the list is empty".into());
    }
    Ok(v)
}

/// Parses seeds: `A..B` (B excluded), `A..=B`, or a comma-separated list.
pub fn parse_seeds(s: &str) -> Result<Vec<u64>, ValueError> {
    let num = |p: &str| -> Result<u64, String> {
        p.trim()
            .parse()
            .map_err(|_| format!("{p:?} is not a seed (a non-negative integer)"))
    };
    let v: Vec<u64> = if let Some((a, b)) = s.split_once("..=") {
        (num(a)?..=num(b)?).collect()
    } else if let Some((a, b)) = s.split_once("..") {
        (num(a)?..num(b)?).collect()
    } else {
        parse_list(s, num)?
    };
    if v.is_empty() {
        return Err(format!("{s:?} gives no seeds").into());
    }
    if v.len() > 1_000_000 {
        return Err(format!("{s:?} gives {} seeds; at most 1e6", v.len()).into());
    }
    Ok(v)
}
