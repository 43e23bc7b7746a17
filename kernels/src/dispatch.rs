//! Which instruction set the kernels run: [`Level`], detected once, overridable with
//! [`set_level`] or the environment variable [`LEVEL_ENV`] (`ADACRED_KERNEL_LEVEL`).
//!
//! Every kernel with a level-specific build is written once, as portable Rust, and compiled
//! three times by the [`multilevel!`](crate::dispatch) macro: plain (the baseline target,
//! SSE2 on x86_64), with `avx2,fma` and with `avx512f,avx512vl,avx2,fma` enabled. A call picks
//! the build of the level its op captured when it was created ([`Isa::current`]), so a forward
//! pass and its backward run on the same level even if [`set_level`] is called in between. The
//! matrix products do not come from the compiler: at [`Level::Avx512`] they run the register
//! tiles of `avx512.rs`, at [`Level::Avx2`] the gemm crate (as candle's matmul), at
//! [`Level::Scalar`] the blocked scalar gemm of `gemm.rs`.

use std::fmt;
use std::str::FromStr;
use std::sync::OnceLock;
use std::sync::atomic::{AtomicU8, Ordering};

/// The environment variable that forces a level: `scalar`, `avx2` or `avx512` (read once, at
/// the first [`level`] call that finds no level set by [`set_level`]).
pub const LEVEL_ENV: &str = "ADACRED_KERNEL_LEVEL";

/// A CPU feature level the kernels are built for, lowest first.
///
/// ```
/// use adacred_kernels::Level;
/// assert_eq!("avx2".parse::<Level>().unwrap(), Level::Avx2);
/// assert!(Level::Scalar < Level::Avx512);
/// assert!(Level::Scalar.is_available());
/// ```
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum Level {
    /// Portable Rust for the baseline target (no intrinsics, no target features), and a
    /// blocked scalar gemm: runs on every CPU.
    Scalar,
    /// x86_64 with AVX2 and FMA: the elementwise kernels compiled for them, the gemm crate for
    /// the matrix products.
    Avx2,
    /// x86_64 with AVX-512F/VL (and AVX2, FMA): the elementwise kernels compiled for them, the
    /// register-tile gemm of `avx512.rs` for the matrix products.
    Avx512,
}

impl Level {
    /// Every level, lowest first.
    pub const ALL: [Level; 3] = [Level::Scalar, Level::Avx2, Level::Avx512];

    /// The name [`LEVEL_ENV`] and [`FromStr`] take: `scalar`, `avx2` or `avx512`.
    pub fn name(self) -> &'static str {
        match self {
            Level::Scalar => "scalar",
            Level::Avx2 => "avx2",
            Level::Avx512 => "avx512",
        }
    }

    /// Whether this CPU runs the level (runtime detection, cached by the standard library).
    pub fn is_available(self) -> bool {
        match self {
            Level::Scalar => true,
            #[cfg(target_arch = "x86_64")]
            Level::Avx2 => {
                std::arch::is_x86_feature_detected!("avx2")
                    && std::arch::is_x86_feature_detected!("fma")
            }
            #[cfg(target_arch = "x86_64")]
            Level::Avx512 => {
                Level::Avx2.is_available()
                    && std::arch::is_x86_feature_detected!("avx512f")
                    && std::arch::is_x86_feature_detected!("avx512vl")
            }
            #[cfg(not(target_arch = "x86_64"))]
            _ => false,
        }
    }

    fn from_u8(v: u8) -> Option<Level> {
        Level::ALL.get(usize::from(v)).copied()
    }
}

impl fmt::Display for Level {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for Level {
    type Err = LevelError;

    /// Parses `scalar`, `avx2` or `avx512` (ASCII case and surrounding spaces ignored).
    fn from_str(s: &str) -> Result<Level, LevelError> {
        let t = s.trim();
        Level::ALL
            .into_iter()
            .find(|l| l.name().eq_ignore_ascii_case(t))
            .ok_or_else(|| LevelError::Unknown {
                value: s.to_string(),
            })
    }
}

/// Why a level cannot be used.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[non_exhaustive]
pub enum LevelError {
    /// A name that is not `scalar`, `avx2` or `avx512`.
    #[error("unknown kernel level {value:?} (allowed: scalar, avx2, avx512)")]
    Unknown {
        /// The name given.
        value: String,
    },
    /// A level this CPU does not run.
    #[error("kernel level {level} is not available on this CPU (available: {available})")]
    Unavailable {
        /// The level asked for.
        level: Level,
        /// The levels this CPU runs, as a list of names.
        available: String,
    },
}

/// The levels this CPU runs, lowest first (always starts with [`Level::Scalar`]).
///
/// ```
/// let levels = adacred_kernels::available_levels();
/// assert_eq!(levels[0], adacred_kernels::Level::Scalar);
/// assert!(levels.contains(&adacred_kernels::level()));
/// ```
pub fn available_levels() -> Vec<Level> {
    Level::ALL
        .into_iter()
        .filter(|l| l.is_available())
        .collect()
}

/// The highest level this CPU runs: the default.
pub fn best_level() -> Level {
    available_levels().last().copied().unwrap_or(Level::Scalar)
}

fn unavailable(level: Level) -> LevelError {
    let names: Vec<&str> = available_levels().iter().map(|l| l.name()).collect();
    LevelError::Unavailable {
        level,
        available: names.join(", "),
    }
}

/// The level [`LEVEL_ENV`] asks for: `Ok(None)` when it is unset (or empty), an error when it
/// names no level or one this CPU does not run. Read once per process, then cached.
///
/// # Errors
/// [`LevelError::Unknown`] or [`LevelError::Unavailable`], as described.
pub fn env_level() -> Result<Option<Level>, LevelError> {
    static ENV: OnceLock<Result<Option<Level>, LevelError>> = OnceLock::new();
    ENV.get_or_init(|| {
        let Some(v) = std::env::var_os(LEVEL_ENV) else {
            return Ok(None);
        };
        let v = v.to_string_lossy();
        if v.trim().is_empty() {
            return Ok(None);
        }
        let level: Level = v.parse()?;
        if level.is_available() {
            Ok(Some(level))
        } else {
            Err(unavailable(level))
        }
    })
    .clone()
}

/// No level chosen yet.
const UNSET: u8 = u8::MAX;
static CURRENT: AtomicU8 = AtomicU8::new(UNSET);

/// The level new fused ops run at: the one last set by [`set_level`]; else the one
/// [`LEVEL_ENV`] names; else [`best_level`]. An unusable [`LEVEL_ENV`] (unknown name, or a
/// level this CPU lacks) does not panic: it falls back to [`best_level`] (always at or below
/// the level asked for, as the levels nest) and prints one line saying so to stderr.
pub fn level() -> Level {
    if let Some(l) = Level::from_u8(CURRENT.load(Ordering::Relaxed)) {
        return l;
    }
    let chosen = match env_level() {
        Ok(Some(l)) => l,
        Ok(None) => best_level(),
        Err(e) => {
            let best = best_level();
            eprintln!("adacred-kernels: {LEVEL_ENV}: {e}; running at {best}");
            best
        }
    };
    // a concurrent `set_level` wins over the default
    match CURRENT.compare_exchange(UNSET, chosen as u8, Ordering::Relaxed, Ordering::Relaxed) {
        Ok(_) => chosen,
        Err(v) => Level::from_u8(v).unwrap_or(chosen),
    }
}

/// Makes `level` the level of every fused op created from now on (ops already in a graph keep
/// theirs, so a backward pass runs at its forward's level); returns the previous level.
/// Overrides [`LEVEL_ENV`]. Process-wide: tests that switch levels must not run concurrently
/// with tests that rely on the level.
///
/// ```
/// use adacred_kernels::{Level, level, set_level};
/// let before = set_level(Level::Scalar).unwrap();
/// assert_eq!(level(), Level::Scalar);
/// set_level(before).unwrap();
/// ```
///
/// # Errors
/// [`LevelError::Unavailable`] if this CPU does not run `level` (nothing changes then).
pub fn set_level(level: Level) -> Result<Level, LevelError> {
    if !level.is_available() {
        return Err(unavailable(level));
    }
    let before = self::level();
    CURRENT.store(level as u8, Ordering::Relaxed);
    Ok(before)
}

/// A level this CPU is known to run: the only way the kernels pick a level-specific build, so
/// an AVX-512 build never runs on a CPU without AVX-512 (an `Isa` is made only from a level
/// that [`Level::is_available`] confirmed).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) struct Isa(Level);

impl Isa {
    /// The current [`level`] (always available: `level` hands out only available levels).
    pub(crate) fn current() -> Isa {
        let l = level();
        debug_assert!(l.is_available());
        Isa(l)
    }

    /// `level`, if this CPU runs it.
    #[cfg(test)]
    pub(crate) fn new(level: Level) -> Option<Isa> {
        level.is_available().then_some(Isa(level))
    }

    /// The level.
    pub(crate) fn level(self) -> Level {
        self.0
    }
}

/// Defines `fn name(isa: Isa, args…)` from one portable body, compiled for every [`Level`]: the
/// body as is (inlined into three clones: plain, `avx2,fma`, `avx512f,avx512vl,avx2,fma`), the
/// clone chosen by `isa`. Functions without a return value (kernels write into slices).
macro_rules! multilevel {
    (
        $(#[$meta:meta])*
        $vis:vis fn $name:ident($isa:ident: Isa $(, $arg:ident: $ty:ty)* $(,)?) $body:block
    ) => {
        $(#[$meta])*
        $vis fn $name($isa: $crate::dispatch::Isa $(, $arg: $ty)*) {
            #[inline(always)]
            fn body($($arg: $ty),*) $body

            #[cfg(target_arch = "x86_64")]
            #[target_feature(enable = "avx2,fma")]
            fn avx2($($arg: $ty),*) {
                body($($arg),*)
            }

            #[cfg(target_arch = "x86_64")]
            #[target_feature(enable = "avx512f,avx512vl,avx2,fma")]
            fn avx512($($arg: $ty),*) {
                body($($arg),*)
            }

            match $isa.level() {
                $crate::dispatch::Level::Scalar => body($($arg),*),
                #[cfg(target_arch = "x86_64")]
                // SAFETY: an `Isa` holds only a level the CPU was detected to run, and
                // `Level::Avx2` requires AVX2 and FMA.
                $crate::dispatch::Level::Avx2 => unsafe { avx2($($arg),*) },
                #[cfg(target_arch = "x86_64")]
                // SAFETY: as above; `Level::Avx512` requires AVX-512F/VL, AVX2 and FMA.
                $crate::dispatch::Level::Avx512 => unsafe { avx512($($arg),*) },
                #[cfg(not(target_arch = "x86_64"))]
                _ => body($($arg),*),
            }
        }
    };
}
pub(crate) use multilevel;

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_round_trip_and_unknown_names_are_errors() {
        for l in Level::ALL {
            assert_eq!(l.name().parse::<Level>().unwrap(), l);
            assert_eq!(format!("{l}"), l.name());
        }
        assert_eq!(" AVX512 ".parse::<Level>().unwrap(), Level::Avx512);
        let e = "sse9".parse::<Level>().unwrap_err();
        assert!(e.to_string().contains("sse9") && e.to_string().contains("scalar"));
    }

    #[test]
    fn levels_nest_and_an_unavailable_level_is_refused() {
        let avail = available_levels();
        assert_eq!(avail[0], Level::Scalar);
        // a level is available only if every lower one is
        for (i, l) in avail.iter().enumerate() {
            assert_eq!(*l, Level::ALL[i]);
        }
        assert_eq!(best_level(), *avail.last().unwrap());
        for l in Level::ALL.into_iter().filter(|l| !l.is_available()) {
            assert!(matches!(
                set_level(l),
                Err(LevelError::Unavailable { level, .. }) if level == l
            ));
            assert!(Isa::new(l).is_none());
        }
    }
}
