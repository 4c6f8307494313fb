//! Typed parameter sets: glob patterns parsed once (at the command line or
//! file edge) or parameter kinds, resolved against a robot's
//! [`ParamSpace`]. A pattern that matches nothing in the space is an error,
//! so that a typo never passes silently.

use super::names::{param_kind, ParamKind, ParamSpace};

/// A pattern that matched no parameter name, or was malformed.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum PatternError {
    /// The pattern names no parameter.
    #[error("'{pattern}' matches no parameter name (names look like a1.x, ra3.ax, b6.z, l2, gain4, theta5.1, beta1, d1, a0.y, ra0.az, b0.z, rb0.ax, t1.x)")]
    NoMatch {
        /// The pattern as given.
        pattern: String,
    },
    /// The glob could not be parsed.
    #[error("'{pattern}' is not a valid glob pattern: {reason}")]
    Invalid {
        /// The pattern as given.
        pattern: String,
        /// Why the glob parser refused it.
        reason: String,
    },
}

#[derive(Clone, Debug)]
enum Selector {
    Pattern {
        text: String,
        matcher: globset::GlobMatcher,
    },
    Kind(ParamKind),
}

impl Selector {
    fn matches(&self, space: &ParamSpace, index: usize) -> bool {
        match self {
            Selector::Pattern { matcher, .. } => matcher.is_match(space.names()[index].as_str()),
            Selector::Kind(k) => param_kind(index) == *k,
        }
    }
}

/// A set of parameters named by glob patterns (`a*.z`, `theta*.1`,
/// `gain?`, plain names) and kinds.
#[derive(Clone, Debug, Default)]
pub struct ParamSet {
    selectors: Vec<Selector>,
}

impl ParamSet {
    /// The empty set.
    pub fn new() -> ParamSet {
        ParamSet::default()
    }

    /// Parse glob patterns (syntax only; names are checked by
    /// [`ParamSet::resolve`]).
    pub fn parse<S: AsRef<str>>(
        patterns: impl IntoIterator<Item = S>,
    ) -> Result<ParamSet, PatternError> {
        let mut set = ParamSet::new();
        for p in patterns {
            let text = p.as_ref().to_string();
            let matcher = globset::GlobBuilder::new(&text)
                .literal_separator(false)
                .build()
                .map_err(|e| PatternError::Invalid {
                    pattern: text.clone(),
                    reason: e.kind().to_string(),
                })?
                .compile_matcher();
            set.selectors.push(Selector::Pattern { text, matcher });
        }
        Ok(set)
    }

    /// Every parameter of the given kinds.
    pub fn kinds(kinds: &[ParamKind]) -> ParamSet {
        ParamSet {
            selectors: kinds.iter().map(|&k| Selector::Kind(k)).collect(),
        }
    }

    /// The union of two sets.
    pub fn union(mut self, other: &ParamSet) -> ParamSet {
        self.selectors.extend(other.selectors.iter().cloned());
        self
    }

    /// Whether the set names nothing.
    pub fn is_empty(&self) -> bool {
        self.selectors.is_empty()
    }

    /// The patterns as written (kinds as `kind:<name>`), for reports.
    pub fn describe(&self) -> Vec<String> {
        self.selectors
            .iter()
            .map(|s| match s {
                Selector::Pattern { text, .. } => text.clone(),
                Selector::Kind(k) => format!("kind:{k:?}").to_lowercase(),
            })
            .collect()
    }

    /// The sorted indices of the set in `space`; a glob pattern that
    /// matches nothing there is an error.
    pub fn resolve(&self, space: &ParamSpace) -> Result<Vec<usize>, PatternError> {
        let mut hit = vec![false; space.len()];
        for s in &self.selectors {
            let mut any = false;
            for (i, h) in hit.iter_mut().enumerate() {
                if s.matches(space, i) {
                    *h = true;
                    any = true;
                }
            }
            if let (false, Selector::Pattern { text, .. }) = (any, s) {
                return Err(PatternError::NoMatch {
                    pattern: text.clone(),
                });
            }
        }
        Ok((0..space.len()).filter(|&i| hit[i]).collect())
    }

    /// Membership of every parameter of `space`.
    pub fn mask(&self, space: &ParamSpace) -> Result<Vec<bool>, PatternError> {
        let mut m = vec![false; space.len()];
        for i in self.resolve(space)? {
            m[i] = true;
        }
        Ok(m)
    }
}

/// Indices of the parameters (legs and target frames) whose names match a
/// glob pattern. A pattern matching nothing is an error.
pub fn match_params(pattern: &str) -> Result<Vec<usize>, PatternError> {
    ParamSet::parse([pattern])?.resolve(&ParamSpace::new(0))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::params::{LEG_PARAMS, N_PARAMS};

    #[test]
    fn globs_match_expected_sets() {
        assert_eq!(match_params("a*.z").unwrap().len(), 7);
        assert_eq!(match_params("theta*.1").unwrap().len(), 6);
        assert_eq!(match_params("gain*").unwrap().len(), 6);
        assert_eq!(match_params("l2").unwrap(), vec![LEG_PARAMS + 9]);
        assert!(matches!(
            match_params("L7"),
            Err(PatternError::NoMatch { .. })
        ));
        // Target points exist only in a space that has them ("t*" would
        // match the encoder offsets theta*).
        let pts = ParamSet::parse(["t?.*"]).unwrap();
        assert!(pts.resolve(&ParamSpace::new(0)).is_err());
        assert_eq!(pts.resolve(&ParamSpace::new(2)).unwrap().len(), 6);
        let kinds = ParamSet::kinds(&[ParamKind::L, ParamKind::Point]);
        let got = kinds.resolve(&ParamSpace::new(1)).unwrap();
        assert_eq!(got.len(), 9);
        assert_eq!(got[8], N_PARAMS + 2);
    }
}
