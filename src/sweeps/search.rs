//! The paper's hyperparameter search: a search space, its configs, and what
//! the runs say about them.
//!
//! The paper: "the hyperparameters and network architectures are identical for
//! each of the discretization methods since our hyperparameter search showed
//! that the best hyperparameters and network architecture were not influenced
//! by the choice in discretization method". A search here is a JSON file: one
//! grid (an object, flag name -> list of values) or a list of grids whose
//! configs are pooled (so `[{}, {"lr": [3e-4, 3e-3]}, {"sigma": [1, 4]}]` is a
//! one-at-a-time study around the defaults; `{}` is the defaults). Every value
//! is set on the figure's config exactly as its flag would set it (`regime`
//! first, since it brings its own defaults), and every config is checked
//! before anything trains or is written; an unknown parameter, a value of the
//! wrong type, an empty list or a value the check rejects is an error naming
//! the file, the parameter and the value. `--sample N` draws N configs of the
//! pooled list (seeded, without replacement) instead of all.
//!
//! Every config x unit x seed is an ordinary sweep run, committed to its own
//! folder `<out>/search/<experiment>/<config id>/` (the id is a hash of the
//! config's settings, so adding configs never renames the old ones), resumed
//! and sharded like every sweep. The summary ranks the configs for each unit
//! by the final-10% return, asks whether one config is best for every unit
//! (the paper's statement), measures how much the units' rankings agree
//! (Kendall's W with its chi-square p-value) and judges the claims of the
//! experiment for every config.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use rand::seq::SliceRandom;
use serde_json::Value;

use crate::error::{DiscoError, Result};
use crate::learning::config::TrainConfig;
use crate::learning::dqn::Regime;
use crate::rng::rng_from_seed;

/// One config of a search: its settings (flag name -> value), id and label.
#[derive(Debug, Clone, PartialEq)]
pub struct SearchConfig {
    /// flag name -> value, in flag order.
    pub settings: Vec<(String, Value)>,
    /// A stable id: `c` and 8 hex digits of a hash of the settings.
    pub id: String,
}

impl SearchConfig {
    /// `lr=0.003 sigma=1`, or `defaults`.
    pub fn label(&self) -> String {
        if self.settings.is_empty() {
            return "defaults".into();
        }
        self.settings
            .iter()
            .map(|(k, v)| format!("{k}={}", v.as_str().map_or(v.to_string(), str::to_string)))
            .collect::<Vec<_>>()
            .join(" ")
    }

    /// The figure's config with this config's settings applied, checked.
    pub fn apply(&self, base: &TrainConfig, file: &Path) -> Result<TrainConfig> {
        let mut cfg = base.clone();
        if let Some((_, v)) = self.settings.iter().find(|(k, _)| k == "regime") {
            let r: Regime = serde_json::from_value(v.clone()).map_err(|e| bad(file, "regime", v, &e.to_string()))?;
            cfg.set_regime(r);
        }
        let mut json = serde_json::to_value(&cfg).expect("a config serialises");
        for (k, v) in &self.settings {
            json[k.replace('-', "_")] = v.clone();
            // One setting at a time, so a wrong type names its parameter.
            serde_json::from_value::<TrainConfig>(json.clone())
                .map_err(|e| bad(file, k, v, &format!("wrong type: {e}")))?;
        }
        let cfg: TrainConfig = serde_json::from_value(json).expect("checked setting by setting");
        cfg.check().map_err(|e| {
            let (k, v) = self
                .settings
                .iter()
                .find(|(k, _)| e.to_string().contains(k.as_str()))
                .cloned()
                .unwrap_or_else(|| ("(a combination)".into(), Value::Null));
            bad(file, &k, &v, &e.to_string())
        })?;
        Ok(cfg)
    }
}

fn bad(file: &Path, param: &str, value: &Value, why: &str) -> DiscoError {
    DiscoError::Malformed {
        path: file.to_path_buf(),
        why: format!("parameter `{param}`, value {value}: {why}"),
    }
}

/// A stable 32-bit FNV-1a hash of the settings' JSON, as 8 hex digits.
fn config_id(settings: &[(String, Value)]) -> String {
    let text = serde_json::to_string(settings).expect("settings serialise");
    let mut h: u32 = 0x811c_9dc5;
    for b in text.bytes() {
        h ^= u32::from(b);
        h = h.wrapping_mul(0x0100_0193);
    }
    format!("c{h:08x}")
}

/// Reads a search file into its configs (every grid expanded, duplicates
/// dropped, in file order), each checked against `base`; with `sample`,
/// `sample` of them drawn with `seed`.
pub fn read_space(file: &Path, base: &TrainConfig, sample: Option<usize>, seed: u64) -> Result<Vec<SearchConfig>> {
    let text = std::fs::read_to_string(file).map_err(|e| DiscoError::io("read", file, e))?;
    let json: Value = serde_json::from_str(&text).map_err(|e| DiscoError::Malformed {
        path: file.to_path_buf(),
        why: format!("not JSON: {e}"),
    })?;
    let grids = match json {
        Value::Array(v) => v,
        v @ Value::Object(_) => vec![v],
        _ => {
            return Err(DiscoError::Malformed {
                path: file.to_path_buf(),
                why: "a search space is an object (flag name -> list of values) or a list of them".into(),
            })
        }
    };
    let mut configs: Vec<SearchConfig> = Vec::new();
    for g in grids {
        let Value::Object(map) = g else {
            return Err(DiscoError::Malformed {
                path: file.to_path_buf(),
                why: "every grid of the list is an object (flag name -> list of values)".into(),
            });
        };
        let mut axes: Vec<(String, Vec<Value>)> = Vec::new();
        for (k, v) in map {
            if !TrainConfig::FLAGS.contains(&k.as_str()) {
                return Err(bad(
                    file,
                    &k,
                    &v,
                    "not a hyperparameter (see --help for the flag names)",
                ));
            }
            let Value::Array(values) = v else {
                return Err(bad(file, &k, &v, "give a list of values"));
            };
            if values.is_empty() {
                return Err(bad(file, &k, &Value::Array(values), "the list of values is empty"));
            }
            axes.push((k, values));
        }
        // Settings in flag order, so the same config always gets the same id.
        axes.sort_by_key(|(k, _)| TrainConfig::FLAGS.iter().position(|f| f == k));
        let mut grid: Vec<Vec<(String, Value)>> = vec![Vec::new()];
        for (k, values) in &axes {
            grid = grid
                .into_iter()
                .flat_map(|s| {
                    values.iter().map(move |v| {
                        let mut s = s.clone();
                        s.push((k.clone(), v.clone()));
                        s
                    })
                })
                .collect();
        }
        for settings in grid {
            let c = SearchConfig {
                id: config_id(&settings),
                settings,
            };
            c.apply(base, file)?;
            if !configs.iter().any(|o| o.id == c.id) {
                configs.push(c);
            }
        }
    }
    if let Some(n) = sample {
        if n == 0 {
            return Err(DiscoError::invalid("sample", 0, "draw at least one config"));
        }
        let mut rng = rng_from_seed(seed);
        configs.shuffle(&mut rng);
        configs.truncate(n);
    }
    Ok(configs)
}

/// The folder of a config's runs.
pub fn config_dir(out_dir: &Path, experiment: &str, id: &str) -> PathBuf {
    out_dir.join("search").join(experiment).join(id)
}

/// Ranks (1 = best) of `values`, ties sharing their mean rank.
pub fn ranks(values: &[f64]) -> Vec<f64> {
    let mut idx: Vec<usize> = (0..values.len()).collect();
    idx.sort_by(|&a, &b| values[b].total_cmp(&values[a]));
    let mut r = vec![0.0; values.len()];
    let mut i = 0;
    while i < idx.len() {
        let mut j = i;
        while j + 1 < idx.len() && values[idx[j + 1]] == values[idx[i]] {
            j += 1;
        }
        let mean = (i + j) as f64 / 2.0 + 1.0;
        for &k in &idx[i..=j] {
            r[k] = mean;
        }
        i = j + 1;
    }
    r
}

/// Kendall's coefficient of concordance W of `m` raters (rows) ranking `n`
/// items (columns) by score, with the tie correction, and the p-value of
/// its chi-square test (m (n - 1) W on n - 1 degrees of freedom). W = 1: every
/// rater ranks the items alike; 0: no agreement. `None` with fewer than 2
/// raters or items.
pub fn kendall_w(scores: &[Vec<f64>]) -> Option<(f64, f64)> {
    let m = scores.len();
    let n = scores.first()?.len();
    if m < 2 || n < 2 {
        return None;
    }
    let r: Vec<Vec<f64>> = scores.iter().map(|s| ranks(s)).collect();
    let totals: Vec<f64> = (0..n).map(|j| r.iter().map(|row| row[j]).sum()).collect();
    let mean = totals.iter().sum::<f64>() / n as f64;
    let s: f64 = totals.iter().map(|t| (t - mean).powi(2)).sum();
    // Tie correction: sum over raters of sum over tie groups of (t^3 - t).
    let mut ties = 0.0;
    for row in &r {
        let mut counts: BTreeMap<u64, f64> = BTreeMap::new();
        for v in row {
            *counts.entry(v.to_bits()).or_default() += 1.0;
        }
        ties += counts.values().map(|t| t * t * t - t).sum::<f64>();
    }
    let (mf, nf) = (m as f64, n as f64);
    let denom = mf * mf * (nf * nf * nf - nf) - mf * ties;
    if denom <= 0.0 {
        return None;
    }
    let w = 12.0 * s / denom;
    let chi2 = mf * (nf - 1.0) * w;
    Some((w, chi2_sf(chi2, nf - 1.0)))
}

/// P(X >= x) for X ~ chi-square with `k` degrees of freedom: the regularised
/// upper incomplete gamma Q(k/2, x/2) (series below a + 1, continued fraction above).
pub fn chi2_sf(x: f64, k: f64) -> f64 {
    if x <= 0.0 {
        return 1.0;
    }
    let (a, x) = (k / 2.0, x / 2.0);
    let lg = ln_gamma(a);
    if x < a + 1.0 {
        let (mut sum, mut term, mut ap) = (1.0 / a, 1.0 / a, a);
        for _ in 0..500 {
            ap += 1.0;
            term *= x / ap;
            sum += term;
            if term.abs() < sum.abs() * 1e-15 {
                break;
            }
        }
        1.0 - sum * (-x + a * x.ln() - lg).exp()
    } else {
        // Lentz's continued fraction for Q.
        let tiny = 1e-300;
        let mut b = x + 1.0 - a;
        let mut c = 1.0 / tiny;
        let mut d = 1.0 / b;
        let mut h = d;
        for i in 1..500 {
            let an = -(i as f64) * (i as f64 - a);
            b += 2.0;
            d = an * d + b;
            if d.abs() < tiny {
                d = tiny;
            }
            c = b + an / c;
            if c.abs() < tiny {
                c = tiny;
            }
            d = 1.0 / d;
            let del = d * c;
            h *= del;
            if (del - 1.0).abs() < 1e-15 {
                break;
            }
        }
        (-x + a * x.ln() - lg).exp() * h
    }
}

/// ln Gamma(x) for x > 0 (Lanczos, g = 7, 9 terms).
fn ln_gamma(x: f64) -> f64 {
    const C: [f64; 9] = [
        0.999_999_999_999_809_9,
        676.520_368_121_885_1,
        -1_259.139_216_722_402_8,
        771.323_428_777_653_1,
        -176.615_029_162_140_6,
        12.507_343_278_686_905,
        -0.138_571_095_265_720_12,
        9.984_369_578_019_572e-6,
        1.505_632_735_149_311_6e-7,
    ];
    if x < 0.5 {
        return std::f64::consts::PI.ln() - (std::f64::consts::PI * x).sin().ln() - ln_gamma(1.0 - x);
    }
    let x = x - 1.0;
    let mut a = C[0];
    let t = x + 7.5;
    for (i, &c) in C.iter().enumerate().skip(1) {
        a += c / (x + i as f64);
    }
    0.5 * (2.0 * std::f64::consts::PI).ln() + (x + 0.5) * t.ln() - t + a.ln()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn write(dir: &Path, text: &str) -> PathBuf {
        let p = dir.join("space.json");
        std::fs::write(&p, text).unwrap();
        p
    }

    #[test]
    fn grids_expand_pool_and_keep_their_ids() {
        let dir = tempfile::tempdir().unwrap();
        let base = TrainConfig::default();
        let p = write(dir.path(), r#"{"sigma": [1, 2], "lr": [3e-4, 1e-3, 3e-3]}"#);
        let c = read_space(&p, &base, None, 0).unwrap();
        assert_eq!(c.len(), 6);
        // Flag order (lr before sigma), whatever the file's order.
        assert_eq!(c[0].label(), "lr=0.0003 sigma=1");
        assert_eq!(c[0].apply(&base, &p).unwrap().lr, 3e-4);
        let p = write(
            dir.path(),
            r#"[{}, {"lr": [3e-3]}, {"regime": ["rllib"], "dueling": [0]}, {"lr": [0.003]}]"#,
        );
        let c = read_space(&p, &base, None, 0).unwrap();
        assert_eq!(
            c.iter().map(SearchConfig::label).collect::<Vec<_>>(),
            ["defaults", "lr=0.003", "regime=rllib dueling=0"]
        );
        let r = c[2].apply(&base, &p).unwrap();
        assert_eq!((r.regime, r.dueling, r.lr), (Regime::Rllib, 0, 5e-4));
        // The same settings give the same id in another file.
        let p2 = write(dir.path(), r#"{"lr": [0.003]}"#);
        assert_eq!(read_space(&p2, &base, None, 0).unwrap()[0].id, c[1].id);
        // Sampling is seeded and without replacement.
        let p = write(dir.path(), r#"{"sigma": [1, 2, 3], "lr": [3e-4, 1e-3, 3e-3]}"#);
        let a = read_space(&p, &base, Some(4), 7).unwrap();
        assert_eq!(a, read_space(&p, &base, Some(4), 7).unwrap());
        assert_eq!(a.len(), 4);
        assert!(a.iter().all(|x| a.iter().filter(|y| y.id == x.id).count() == 1));
    }

    #[test]
    fn bad_spaces_name_the_file_the_parameter_and_the_value() {
        let dir = tempfile::tempdir().unwrap();
        let base = TrainConfig::default();
        for (text, want) in [
            (r#"{"learning-rate": [1e-3]}"#, "`learning-rate`"),
            (r#"{"lr": ["fast"]}"#, "\"fast\""),
            (r#"{"lr": []}"#, "empty"),
            (r#"{"lr": [-1.0]}"#, "-1.0"),
            (r#"{"regime": ["tf"]}"#, "\"tf\""),
            (r#"{"lr": 1e-3}"#, "list"),
            (r#"{"optimizer": ["lbfgs"]}"#, "\"lbfgs\""),
        ] {
            let p = write(dir.path(), text);
            let e = read_space(&p, &base, None, 0).unwrap_err().to_string();
            assert!(e.contains("space.json") && e.contains(want), "{text}: {e}");
        }
    }

    /// Kendall's W: identical rankings give 1 (p small for enough items),
    /// reversed ones of two raters 0; and the chi-square tail matches known
    /// values (chi2(2) at 5.991 = 0.05; chi2(10) at 18.307 = 0.05).
    #[test]
    fn kendall_w_and_the_chi_square_tail() {
        let same = vec![vec![1.0, 2.0, 3.0, 4.0, 5.0]; 4];
        let (w, p) = kendall_w(&same).unwrap();
        assert!((w - 1.0).abs() < 1e-12 && p < 0.01, "{w} {p}");
        let (w, _) = kendall_w(&[vec![1.0, 2.0, 3.0], vec![3.0, 2.0, 1.0]]).unwrap();
        assert!(w.abs() < 1e-12, "{w}");
        assert!((chi2_sf(5.991, 2.0) - 0.05).abs() < 1e-3);
        assert!((chi2_sf(18.307, 10.0) - 0.05).abs() < 1e-3);
        assert!((chi2_sf(0.5, 3.0) - 0.918_7).abs() < 1e-3);
        assert_eq!(ranks(&[3.0, 1.0, 3.0]), vec![1.5, 3.0, 1.5]);
    }
}
