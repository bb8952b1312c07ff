//! The simulation a plant FMU holds, as its FMU state sees it.
//!
//! A plant FMU's simulation is a MuJoCo model loaded from the FMU's own `resources/`. Its FMU
//! state holds only what evolves ([`Restorable::Saved`]: MuJoCo's integration state, noise
//! generators, the gyro's clock), never MJCF or any other text: a state decoded from bytes is a
//! [`SimSlot::Saved`] until [`SimSlot::accept`] restores it into a simulation the instance loaded
//! itself (checked against the device's name and MJCF hash, sizes, time).
use serde::de::DeserializeOwned;
use serde::{Deserialize, Deserializer, Serialize, Serializer};

/// A simulation that can be saved into an FMU state and restored from one.
pub trait Restorable: Clone + std::fmt::Debug {
    type Saved: Clone + std::fmt::Debug + Serialize + DeserializeOwned;
    fn save(&self) -> Self::Saved;
    /// Restores `saved` into `self`, a simulation freshly loaded with the state's parameters;
    /// `t` is the FMU time of the state, `since_start` its time since the experiment's start.
    /// Nothing is changed on an `Err`.
    fn restore(&mut self, saved: &Self::Saved, t: f64, since_start: f64) -> Result<(), String>;
}

/// No simulation (before initialisation), a live one, or one decoded from a state and not yet
/// accepted (only between decoding and [`SimSlot::accept`]).
#[derive(Clone, Debug)]
pub enum SimSlot<T: Restorable> {
    Empty,
    Live(T),
    Saved(T::Saved),
}

impl<T: Restorable> SimSlot<T> {
    pub fn live(&self) -> Option<&T> {
        match self {
            SimSlot::Live(t) => Some(t),
            _ => None,
        }
    }

    pub fn live_mut(&mut self) -> Option<&mut T> {
        match self {
            SimSlot::Live(t) => Some(t),
            _ => None,
        }
    }

    /// Turns a decoded [`SimSlot::Saved`] into a live simulation: `fresh` (the slot of the
    /// instance's model rebuilt from the state's parameters and initialised) is cloned and the
    /// saved part restored into it.
    pub fn accept(&mut self, fresh: &SimSlot<T>, t: f64, since_start: f64) -> Result<(), String> {
        let SimSlot::Saved(saved) = self else {
            return Err("a state saved after initialisation holds no simulation".into());
        };
        let mut live = fresh.live().ok_or("the instance's own simulation is not loaded")?.clone();
        live.restore(saved, t, since_start)?;
        *self = SimSlot::Live(live);
        Ok(())
    }
}

impl<T: Restorable> Serialize for SimSlot<T> {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        match self {
            SimSlot::Empty => None::<T::Saved>.serialize(s),
            SimSlot::Live(t) => Some(t.save()).serialize(s),
            SimSlot::Saved(saved) => Some(saved).serialize(s),
        }
    }
}

impl<'de, T: Restorable> Deserialize<'de> for SimSlot<T> {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        Ok(match Option::<T::Saved>::deserialize(d)? {
            None => SimSlot::Empty,
            Some(saved) => SimSlot::Saved(saved),
        })
    }
}

impl Restorable for crate::scanner::Scanner {
    type Saved = crate::scanner::ScannerState;
    fn save(&self) -> Self::Saved {
        crate::scanner::Scanner::save(self)
    }
    fn restore(&mut self, saved: &Self::Saved, t: f64, since_start: f64) -> Result<(), String> {
        crate::scanner::Scanner::restore(self, saved, t, since_start)
    }
}

impl Restorable for crate::stage::Stage {
    type Saved = crate::stage::StageState;
    fn save(&self) -> Self::Saved {
        crate::stage::Stage::save(self)
    }
    fn restore(&mut self, saved: &Self::Saved, t: f64, since_start: f64) -> Result<(), String> {
        crate::stage::Stage::restore(self, saved, t, since_start)
    }
}
