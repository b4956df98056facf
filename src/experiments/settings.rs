//! The shared settings of the claims-by-setting map: each a set of trainer
//! flags applied to all four of the paper's experiments, at the paper's
//! budgets, for every unit and baseline.
//!
//! The four, and why (chosen before their runs):
//! - `defaults`: the suite's own choices (the README's "Choices that are ours", the book's choices page).
//! - `lr3e-4`: Adam lr 3e-4, which the 3-seed search pointed to as the one
//!   whose Complex Matrix looks most like the paper's (slower learners, STE
//!   first); never confirmed on more seeds before this map.
//! - `lr3e-3`: the search's best shared setting by a rule fixed before any
//!   map run ([`best_by_mean_rank`]): of the Complex Matrix search's configs
//!   (the only search over the whole space, 24 configs x 7 units x 3 seeds)
//!   that change only flags every experiment takes (not the budget) and are
//!   not already a setting here, the lowest mean over the five units of the
//!   normalised rank (0 = the unit's best config, 1 = its worst), ties to the
//!   first listed. `analysis/search/complex_matrix.md` gives lr 3e-3 a mean
//!   normalised rank of 0.148, then eps-end 0.02 and 128-wide networks
//!   (0.191); the test below recomputes it from that file.
//! - `rllib`: RLlib 1.x DQN's defaults, the paper's own framework.

/// One shared setting.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Setting {
    /// Its name (the run set's file name, the map's column).
    pub name: &'static str,
    /// The trainer flags it adds to every experiment.
    pub flags: &'static [&'static str],
    /// Why it is in the map.
    pub why: &'static str,
}

/// The map's settings, in column order.
pub const SETTINGS: [Setting; 4] = [
    Setting {
        name: "defaults",
        flags: &[],
        why: "the suite's defaults",
    },
    Setting {
        name: "lr3e-4",
        flags: &["--lr", "3e-4"],
        why: "Adam lr 3e-4 (the search's paper-like Complex Matrix)",
    },
    Setting {
        name: "lr3e-3",
        flags: &["--lr", "3e-3"],
        why: "Adam lr 3e-3 (the search's best mean normalised rank)",
    },
    Setting {
        name: "rllib",
        // `--model dial`: the column was trained with our networks before
        // `--regime rllib` brought RLlib's model (the arm `h2-rllib-model`).
        flags: &["--regime", "rllib", "--model", "dial"],
        why: "RLlib 1.x DQN defaults (the paper's framework), our networks",
    },
];

/// A setting by name; an unknown name is an error listing the known ones.
pub fn by_name(name: &str) -> crate::Result<Setting> {
    SETTINGS.iter().copied().find(|s| s.name == name).ok_or_else(|| {
        crate::DiscoError::invalid(
            "setting",
            name,
            format!(
                "expected one of {}",
                SETTINGS.iter().map(|s| s.name).collect::<Vec<_>>().join(", ")
            ),
        )
    })
}

/// The rule that picked `lr3e-3`: given each config's label and its score
/// per unit (higher is better), every config's mean over units of its
/// normalised rank among all configs (rank / (configs - 1), 0 = best); of the
/// configs whose label contains none of `excluded`, the lowest, ties to the first.
pub fn best_by_mean_rank<'a>(configs: &'a [(String, Vec<f64>)], excluded: &[&str]) -> Option<(&'a str, f64)> {
    let n = configs.len();
    let units = configs.first()?.1.len();
    let mut mean_rank = vec![0.0; n];
    for u in 0..units {
        let mut order: Vec<usize> = (0..n).collect();
        order.sort_by(|&a, &b| configs[b].1[u].total_cmp(&configs[a].1[u]));
        for (r, &i) in order.iter().enumerate() {
            mean_rank[i] += r as f64 / (n.max(2) - 1) as f64 / units as f64;
        }
    }
    (0..n)
        .filter(|&i| !excluded.iter().any(|x| configs[i].0.contains(x)))
        .min_by(|&a, &b| mean_rank[a].total_cmp(&mean_rank[b]).then(a.cmp(&b)))
        .map(|i| (configs[i].0.as_str(), mean_rank[i]))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The rule, rerun on the committed Complex Matrix search, picks lr 3e-3
    /// (the search ranks its 24 configs over all of them; the settings that
    /// are already in the map and the budget-changing config are not candidates,
    /// but they count in every unit's ranking).
    #[test]
    fn the_search_picks_lr_3e_3_by_mean_normalised_rank() {
        let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
        let md = std::fs::read_to_string(root.join("analysis/search/complex_matrix.md")).unwrap();
        let configs: Vec<(String, Vec<f64>)> = md
            .lines()
            .filter(|l| l.starts_with("| ") && l.contains(" | `c"))
            .map(|l| {
                let cells: Vec<&str> = l.trim_matches('|').split('|').map(str::trim).collect();
                let scores = cells[3..8].iter().map(|c| c.parse().unwrap()).collect();
                (cells[2].to_string(), scores)
            })
            .collect();
        assert_eq!(configs.len(), 24);
        // The candidates: not a setting of the map already, not a budget.
        let excluded = ["defaults", "lr=0.0003", "regime=rllib", "iterations="];
        let (label, rank) = best_by_mean_rank(&configs, &excluded).unwrap();
        assert_eq!(label, "lr=0.003");
        assert!((rank - 0.148).abs() < 1e-3, "{rank}");
        let (label, _) = best_by_mean_rank(&configs, &["lr=0.003"]).unwrap();
        assert_eq!(
            label, "eps-end=0.02",
            "the runner-up ties 128-wide nets and comes first"
        );
        assert_eq!(by_name("lr3e-3").unwrap().flags, ["--lr", "3e-3"]);
        assert!(by_name("nope").is_err());
    }
}
