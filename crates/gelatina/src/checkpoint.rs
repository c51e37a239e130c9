//! A run's complete state as a flat list of 64-bit words, so that a run stopped at a frame goes
//! on from it bit for bit (docs/reliability.md, "Resume").
//!
//! Every stateful part of a simulator writes and reads itself through one function,
//! [`Persist::persist`], given an [`Archive`] that either saves or loads: the fields are visited
//! in one order for both directions, so a checkpoint cannot be written in one layout and read in
//! another. Floats travel as their bits (full precision, NaN payloads included), counts and
//! indices as integers, enums as a tag word then their fields, sets sorted (their iteration
//! order is the hasher's, and a checkpoint must be the same bytes run after run).
//!
//! What a checkpoint leaves out: the model (read-only, rebuilt from the scene: a resumed run
//! checks it is the same one through the scene's hash, outside the engine), factorizations
//! (rebuilt on load from the matrix entries they were computed from, which is exact: the
//! numeric factorization of the same entries gives the same factor), scratch that every use
//! overwrites first, and wall-clock timings (they belong to the process that measured them).

use std::collections::{HashMap, HashSet};
use std::hash::Hash;

use crate::error::{GelatinaError, Result};
use crate::{Mat3, Vec3};

/// The first word of every checkpoint ("gelaCKPT" in ASCII).
const MAGIC: u64 = u64::from_le_bytes(*b"gelaCKPT");
/// The layout's version: raised whenever a persisted field is added, removed or reordered, so
/// a checkpoint of another layout is refused rather than misread.
pub const CHECKPOINT_LAYOUT: u64 = 2;

/// Saves into or loads from a checkpoint's words.
pub struct Archive<'a> {
    mode: Mode<'a>,
}

enum Mode<'a> {
    Save(&'a mut Vec<u64>),
    Load { words: &'a [u64], at: usize },
}

/// A part of the state that saves and loads itself (one function for both: see the module).
pub trait Persist {
    /// Writes `self` into the archive when saving; overwrites it from the archive when loading.
    fn persist(&mut self, ar: &mut Archive<'_>) -> Result<()>;
}

fn damaged(what: &str) -> GelatinaError {
    GelatinaError::Checkpoint(format!(
        "the checkpoint is damaged or was written by another build of the engine ({what}); \
         start the run again without resuming"
    ))
}

impl<'a> Archive<'a> {
    /// An archive that appends to `out`, starting with the header (magic word and layout).
    pub fn saving(out: &'a mut Vec<u64>) -> Archive<'a> {
        out.clear();
        out.push(MAGIC);
        out.push(CHECKPOINT_LAYOUT);
        Archive { mode: Mode::Save(out) }
    }

    /// An archive that reads `words`, after checking the header.
    pub fn loading(words: &'a [u64]) -> Result<Archive<'a>> {
        match words {
            [MAGIC, CHECKPOINT_LAYOUT, ..] => Ok(Archive { mode: Mode::Load { words, at: 2 } }),
            [MAGIC, layout, ..] => Err(GelatinaError::Checkpoint(format!(
                "the checkpoint has layout {layout}, and this build of the engine reads layout {CHECKPOINT_LAYOUT}: \
                 resume it with the version that wrote it, or start the run again"
            ))),
            _ => Err(damaged("it does not start with the checkpoint header")),
        }
    }

    /// Whether this archive loads (so derived data must be rebuilt after the fields).
    pub fn is_loading(&self) -> bool {
        matches!(self.mode, Mode::Load { .. })
    }

    /// Checks that a load used every word.
    pub fn finish(self) -> Result<()> {
        match self.mode {
            Mode::Load { words, at } if at != words.len() => Err(damaged(&format!("{} words left over after the state", words.len() - at))),
            _ => Ok(()),
        }
    }

    /// One word, in or out.
    pub fn word(&mut self, w: &mut u64) -> Result<()> {
        match &mut self.mode {
            Mode::Save(out) => out.push(*w),
            Mode::Load { words, at } => {
                *w = *words.get(*at).ok_or_else(|| damaged("it ends early"))?;
                *at += 1;
            }
        }
        Ok(())
    }

    /// A length: saved as given; loaded, checked against the words left (every element takes at
    /// least one), so a damaged length cannot ask for unbounded memory.
    pub fn len(&mut self, len: usize) -> Result<usize> {
        let mut w = len as u64;
        self.word(&mut w)?;
        if let Mode::Load { words, at } = &self.mode {
            if w > (words.len() - *at) as u64 {
                return Err(damaged(&format!("a list of {w} elements in {} words", words.len() - *at)));
            }
        }
        Ok(w as usize)
    }

    /// Persists `value` (shorthand for `value.persist(self)`).
    pub fn item<T: Persist + ?Sized>(&mut self, value: &mut T) -> Result<()> {
        value.persist(self)
    }

    /// Persists a list whose length is fixed by the model (loading one of another length fails):
    /// for storage sized once, that a load must not reallocate.
    pub fn fixed<T: Persist>(&mut self, values: &mut [T]) -> Result<()> {
        let n = self.len(values.len())?;
        if n != values.len() {
            return Err(damaged(&format!("a list of {n} elements where the model has {}", values.len())));
        }
        values.iter_mut().try_for_each(|v| v.persist(self))
    }

    /// Persists a set as a sorted list (a set's iteration order is its hasher's).
    pub fn set<T: Persist + Default + Ord + Hash + Eq + Clone>(&mut self, set: &mut HashSet<T>) -> Result<()> {
        let mut items: Vec<T> = set.iter().cloned().collect();
        items.sort_unstable();
        self.item(&mut items)?;
        if self.is_loading() {
            set.clear();
            set.extend(items);
        }
        Ok(())
    }

    /// Persists a map as a list of pairs sorted by key.
    pub fn map<K, V>(&mut self, map: &mut HashMap<K, V>) -> Result<()>
    where
        K: Persist + Default + Ord + Hash + Eq + Clone,
        V: Persist + Default + Clone,
    {
        let mut items: Vec<(K, V)> = map.iter().map(|(k, v)| (k.clone(), v.clone())).collect();
        items.sort_unstable_by(|a, b| a.0.cmp(&b.0));
        self.item(&mut items)?;
        if self.is_loading() {
            map.clear();
            map.extend(items);
        }
        Ok(())
    }

    /// An enum's tag: saved as given, loaded checked below `count`.
    pub fn tag(&mut self, tag: u64, count: u64, what: &str) -> Result<u64> {
        let mut w = tag;
        self.word(&mut w)?;
        if w >= count {
            return Err(damaged(&format!("{what} has kind {w}")));
        }
        Ok(w)
    }
}

impl Persist for u64 {
    fn persist(&mut self, ar: &mut Archive<'_>) -> Result<()> {
        ar.word(self)
    }
}

impl Persist for f64 {
    fn persist(&mut self, ar: &mut Archive<'_>) -> Result<()> {
        let mut w = self.to_bits();
        ar.word(&mut w)?;
        *self = f64::from_bits(w);
        Ok(())
    }
}

impl Persist for usize {
    fn persist(&mut self, ar: &mut Archive<'_>) -> Result<()> {
        let mut w = *self as u64;
        ar.word(&mut w)?;
        *self = usize::try_from(w).map_err(|_| damaged("an index out of range"))?;
        Ok(())
    }
}

impl Persist for u32 {
    fn persist(&mut self, ar: &mut Archive<'_>) -> Result<()> {
        let mut w = u64::from(*self);
        ar.word(&mut w)?;
        *self = u32::try_from(w).map_err(|_| damaged("an index out of range"))?;
        Ok(())
    }
}

impl Persist for bool {
    fn persist(&mut self, ar: &mut Archive<'_>) -> Result<()> {
        *self = ar.tag(u64::from(*self), 2, "a flag")? == 1;
        Ok(())
    }
}

impl Persist for Vec3 {
    fn persist(&mut self, ar: &mut Archive<'_>) -> Result<()> {
        self.iter_mut().try_for_each(|c| c.persist(ar))
    }
}

impl Persist for Mat3 {
    fn persist(&mut self, ar: &mut Archive<'_>) -> Result<()> {
        self.iter_mut().try_for_each(|c| c.persist(ar))
    }
}

impl<T: Persist, const N: usize> Persist for [T; N] {
    fn persist(&mut self, ar: &mut Archive<'_>) -> Result<()> {
        self.iter_mut().try_for_each(|c| c.persist(ar))
    }
}

impl<A: Persist, B: Persist> Persist for (A, B) {
    fn persist(&mut self, ar: &mut Archive<'_>) -> Result<()> {
        self.0.persist(ar)?;
        self.1.persist(ar)
    }
}

impl<A: Persist, B: Persist, C: Persist> Persist for (A, B, C) {
    fn persist(&mut self, ar: &mut Archive<'_>) -> Result<()> {
        self.0.persist(ar)?;
        self.1.persist(ar)?;
        self.2.persist(ar)
    }
}

/// A list of any length (a load resizes it).
impl<T: Persist + Default> Persist for Vec<T> {
    fn persist(&mut self, ar: &mut Archive<'_>) -> Result<()> {
        let n = ar.len(self.len())?;
        if ar.is_loading() {
            self.clear();
            self.resize_with(n, T::default);
        }
        self.iter_mut().try_for_each(|v| v.persist(ar))
    }
}

impl<T: Persist + Default> Persist for Option<T> {
    fn persist(&mut self, ar: &mut Archive<'_>) -> Result<()> {
        let some = ar.tag(u64::from(self.is_some()), 2, "an optional value")? == 1;
        if ar.is_loading() {
            *self = some.then(T::default);
        }
        match self {
            Some(v) => v.persist(ar),
            None => Ok(()),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[derive(Default, Debug, PartialEq)]
    struct Sample {
        t: f64,
        v: Vec<Vec3>,
        flag: Option<usize>,
        seen: HashSet<u64>,
    }

    impl Persist for Sample {
        fn persist(&mut self, ar: &mut Archive<'_>) -> Result<()> {
            ar.item(&mut self.t)?;
            ar.item(&mut self.v)?;
            ar.item(&mut self.flag)?;
            ar.set(&mut self.seen)
        }
    }

    fn sample() -> Sample {
        Sample { t: -0.0, v: vec![Vec3::new(1.0, f64::NAN, f64::MIN_POSITIVE / 4.0)], flag: Some(7), seen: [3, 1, 2].into_iter().collect() }
    }

    fn save(s: &mut Sample) -> Vec<u64> {
        let mut words = Vec::new();
        let mut ar = Archive::saving(&mut words);
        s.persist(&mut ar).unwrap();
        ar.finish().unwrap();
        words
    }

    #[test]
    fn a_round_trip_keeps_every_bit() {
        let mut a = sample();
        let words = save(&mut a);
        let mut b = Sample::default();
        let mut ar = Archive::loading(&words).unwrap();
        b.persist(&mut ar).unwrap();
        ar.finish().unwrap();
        assert_eq!(a.t.to_bits(), b.t.to_bits());
        let bits = |s: &Sample| s.v.iter().flat_map(|p| p.iter().map(|c| c.to_bits()).collect::<Vec<_>>()).collect::<Vec<_>>();
        assert_eq!(bits(&a), bits(&b));
        assert_eq!((a.flag, &a.seen), (b.flag, &b.seen));
        // The same state gives the same words (the set is sorted, not in its hasher's order).
        assert_eq!(words, save(&mut b));
    }

    #[test]
    fn damaged_words_are_refused_with_a_reason() {
        let words = save(&mut sample());
        for cut in [0, 1, 2, 5, words.len() - 1] {
            let mut s = Sample::default();
            let result = Archive::loading(&words[..cut]).and_then(|mut ar| {
                s.persist(&mut ar)?;
                ar.finish()
            });
            assert!(matches!(result, Err(GelatinaError::Checkpoint(_))), "cut at {cut}: {result:?}");
        }
        let mut long = words.clone();
        long.push(0);
        let mut ar = Archive::loading(&long).unwrap();
        sample().persist(&mut ar).unwrap();
        assert!(ar.finish().is_err());
        let mut other = words.clone();
        other[1] = CHECKPOINT_LAYOUT + 1;
        let err = Archive::loading(&other).err().unwrap().to_string();
        assert!(err.contains("layout"), "{err}");
        // A huge length asks for no memory: it is refused against the words left.
        let mut huge = words;
        huge[3] = u64::MAX / 2;
        let mut ar = Archive::loading(&huge).unwrap();
        assert!(Sample::default().persist(&mut ar).is_err());
    }
}
