//! The viseme corpus (paper §3.1): 10 vowels and 8 consonants in 3 vocalic contexts, each a
//! combination of ICT-FaceKit's speech expressions, read from `data/visemes.toml` (embedded).
use std::collections::BTreeMap;

use serde::Deserialize;

/// The corpus file shipped with fsp.
pub const VISEMES_TOML: &str = include_str!("../data/visemes.toml");

/// One corpus entry.
#[derive(Debug, Clone, PartialEq, Deserialize)]
pub struct Viseme {
    /// IPA symbol; consonants carry their context, e.g. `p_a` is [p] in [apa].
    pub name: String,
    /// One line of phonetic rationale.
    pub why: String,
    /// Expression weights; a name without `_L`/`_R` sets both sides.
    pub weights: BTreeMap<String, f64>,
    /// Close the lips: add mouthClose until the midline gap is `closed_gap_mm`.
    #[serde(default)]
    pub close_lips: bool,
}

/// The rest shape's recipe.
#[derive(Debug, Clone, PartialEq, Deserialize)]
pub struct Rest {
    pub why: String,
    pub weights: BTreeMap<String, f64>,
}

/// The whole corpus file.
#[derive(Debug, Clone, PartialEq, Deserialize)]
pub struct Corpus {
    pub closed_gap_mm: f64,
    pub rest: Rest,
    #[serde(rename = "viseme")]
    pub visemes: Vec<Viseme>,
}

/// Errors reading a corpus file.
#[derive(Debug, thiserror::Error)]
pub enum CorpusError {
    #[error("viseme corpus is not valid TOML: {0}")]
    Toml(#[from] toml::de::Error),
    #[error("viseme {viseme}: unknown expression {expression:?} (known: those of ICT-FaceKit Light, e.g. jawOpen, mouthPucker, mouthStretch)")]
    UnknownExpression { viseme: String, expression: String },
    #[error("viseme {viseme}: weight {weight} of {expression} is outside [0, 1]")]
    Weight {
        viseme: String,
        expression: String,
        weight: f64,
    },
}

/// The rounded vowels, the bilabials and the labiodentals of the corpus, by name prefix.
pub fn is_rounded_vowel(name: &str) -> bool {
    matches!(name, "y" | "u" | "o" | "ɔ" | "ø" | "œ")
}
/// [p] [b] [m] in any context.
pub fn is_bilabial(name: &str) -> bool {
    name.starts_with("p_") || name.starts_with("b_") || name.starts_with("m_")
}
/// [f] [v] in any context.
pub fn is_labiodental(name: &str) -> bool {
    name.starts_with("f_") || name.starts_with("v_")
}

impl Corpus {
    /// Parses and checks a corpus; `known` says whether an expression name exists.
    pub fn parse(text: &str, known: impl Fn(&str) -> bool) -> Result<Self, CorpusError> {
        let c: Corpus = toml::from_str(text)?;
        let rest_name = "rest".to_string();
        let all = c
            .visemes
            .iter()
            .map(|v| (&v.name, &v.weights))
            .chain(std::iter::once((&rest_name, &c.rest.weights)));
        for (name, weights) in all {
            for (e, &w) in weights {
                if !known(e) {
                    return Err(CorpusError::UnknownExpression {
                        viseme: name.clone(),
                        expression: e.clone(),
                    });
                }
                if !(0.0..=1.0).contains(&w) {
                    return Err(CorpusError::Weight {
                        viseme: name.clone(),
                        expression: e.clone(),
                        weight: w,
                    });
                }
            }
        }
        Ok(c)
    }
}
