//! The one style table of every figure: each series (learner, heuristic,
//! ablation arm, variant) has one colour and line style wherever it appears.
//! Learners are solid, heuristics dashed, paper-scale and paper-literal
//! variants dotted. A name the table does not know gets the first
//! [`FALLBACK`] colour no other series of its figure uses.

/// Line style of a series.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum Dash {
    /// Learners.
    Solid,
    /// Heuristic references.
    Dashed,
    /// Paper-scale / paper-literal variants.
    Dotted,
}

impl Dash {
    /// The SVG `stroke-dasharray` value (`None` for solid).
    pub fn dasharray(self) -> Option<&'static str> {
        match self {
            Dash::Solid => None,
            Dash::Dashed => Some("7 4"),
            Dash::Dotted => Some("1.5 3"),
        }
    }

    /// Name used in the SVG's `data-dash` attribute.
    pub fn name(self) -> &'static str {
        match self {
            Dash::Solid => "solid",
            Dash::Dashed => "dashed",
            Dash::Dotted => "dotted",
        }
    }
}

/// Colour (`#rrggbb`) and line style of one series.
#[derive(Clone, Debug, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub struct Style {
    /// Stroke and fill colour.
    pub colour: String,
    /// Line style.
    pub dash: Dash,
}

impl Style {
    fn new(colour: &str, dash: Dash) -> Style {
        Style {
            colour: colour.to_string(),
            dash,
        }
    }
}

/// Named series and their colour and style (names as the figures' legends
/// write them, without the suffixes [`base_name`] strips).
const TABLE: [(&str, &str, Dash); 27] = [
    ("GAT-EPS-PPO", "#1f77b4", Dash::Solid),
    ("MAPPO", "#ff7f0e", Dash::Solid),
    ("IPPO", "#2ca02c", Dash::Solid),
    ("MADDPG", "#d62728", Dash::Solid),
    ("EPS-PPO", "#9467bd", Dash::Solid),
    ("PS-PPO", "#e377c2", Dash::Solid),
    ("hover", "#7f7f7f", Dash::Dashed),
    ("greedy", "#222222", Dash::Dashed),
    ("voronoi-greedy", "#8c564b", Dash::Dashed),
    ("oracle", "#bcbd22", Dash::Dashed),
    // Fig. 13–15.
    (
        "GAT-EPS-PPO specialised (trained at M)",
        "#1f77b4",
        Dash::Solid,
    ),
    (
        "GAT-EPS-PPO general (trained at M=7)",
        "#17becf",
        Dash::Solid,
    ),
    // Ablation arms (`--fig ablation`) and the paper-literal figure.
    ("defaults", "#1f77b4", Dash::Solid),
    (
        "defaults (own credit, w 0.2/0.8, ego map)",
        "#1f77b4",
        Dash::Solid,
    ),
    ("− gain (unvisited_gain 0)", "#e7298a", Dash::Solid),
    ("− Voronoi target (nearest)", "#66a61e", Dash::Solid),
    ("− navigation features", "#e6ab02", Dash::Solid),
    ("− new-cell bonus", "#a6761d", Dash::Solid),
    ("− reward scale 0.1", "#d95f02", Dash::Solid),
    ("− LR annealing", "#1b9e77", Dash::Solid),
    ("− norm move clip (box)", "#fb9a99", Dash::Solid),
    ("− own credit (team)", "#843c39", Dash::Solid),
    ("− task weights (w 0.5/0.5)", "#393b79", Dash::Solid),
    ("− ego map (absolute)", "#637939", Dash::Solid),
    ("− GAT (EPS-PPO)", "#9467bd", Dash::Solid),
    ("paper literal (all three)", "#1f77b4", Dash::Dotted),
    ("target 475", "#222222", Dash::Dashed),
];

/// The same change in the paper-literal figure as in the ablation.
const ALIASES: [(&str, &str); 3] = [
    ("team credit", "− own credit (team)"),
    ("w1 = w2 = 0.5", "− task weights (w 0.5/0.5)"),
    ("absolute map", "− ego map (absolute)"),
];

/// Colours for names outside [`TABLE`], in order of preference.
pub const FALLBACK: [&str; 20] = [
    "#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd", "#8c564b", "#e377c2", "#7f7f7f",
    "#bcbd22", "#17becf", "#e7298a", "#66a61e", "#e6ab02", "#a6761d", "#d95f02", "#1b9e77",
    "#fb9a99", "#843c39", "#393b79", "#637939",
];

/// `name` without the figure-specific suffixes ` (test mean)` and ` (n=K)`.
pub fn base_name(name: &str) -> &str {
    let mut s = name.trim();
    if let Some(t) = s.strip_suffix(" (test mean)") {
        s = t;
    }
    if let Some(open) = s.rfind(" (n=") {
        if s.ends_with(')') && s[open + 4..s.len() - 1].chars().all(|c| c.is_ascii_digit()) {
            s = &s[..open];
        }
    }
    s
}

/// The table's style of `name`, if it has one: ` (normalized)` keeps the
/// learner's style, ` (paper scale)` its colour dotted.
pub fn lookup(name: &str) -> Option<Style> {
    let name = base_name(name);
    let name = ALIASES
        .iter()
        .find(|(a, _)| *a == name)
        .map_or(name, |(_, b)| b);
    let find = |n: &str| {
        TABLE
            .iter()
            .find(|(t, _, _)| *t == n)
            .map(|(_, c, d)| Style::new(c, *d))
    };
    if let Some(l) = name.strip_suffix(" (normalized)") {
        return find(l);
    }
    if let Some(l) = name.strip_suffix(" (paper scale)") {
        return find(l).map(|s| Style::new(&s.colour, Dash::Dotted));
    }
    find(name)
}

/// Styles of one figure's series `names`, in order: the table's where it has
/// one and no earlier series of the figure took it, else the first
/// [`FALLBACK`] colour unused in the figure (solid; dashed, then dotted once
/// all colours are used). No two results are equal.
pub fn assign(names: &[&str]) -> Vec<Style> {
    let mut used: Vec<Style> = Vec::new();
    for name in names {
        let taken = |s: &Style, used: &[Style]| used.contains(s);
        let style = match lookup(name) {
            Some(s) if !taken(&s, &used) => s,
            wanted => {
                let first = wanted.map_or(Dash::Solid, |s| s.dash);
                let candidates = [first, Dash::Solid, Dash::Dashed, Dash::Dotted]
                    .into_iter()
                    .flat_map(|d| FALLBACK.iter().map(move |c| Style::new(c, d)));
                let fresh =
                    |s: &Style| s.dash == first && !used.iter().any(|u| u.colour == s.colour);
                candidates
                    .clone()
                    .find(fresh)
                    .or_else(|| candidates.clone().find(|s| !taken(s, &used)))
                    .unwrap_or_else(|| Style::new("#000000", first))
            }
        };
        used.push(style);
    }
    used
}
