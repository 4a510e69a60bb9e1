//! Multi-compartment trees (spec §2 and §9): children sit just before their
//! parent; each compartment, in index order, may pop the values its children
//! pushed onto the core's dendritic stack, join them into its own input, and
//! push its own value for its parent.
//!
//! A stack entry is a value (the child's v or u) and a condition (the child's
//! `v > vth` this step). The join acts on the parent's input `u2 = u + bias`
//! before the voltage update (§1 step 5), with operands A (pushed first) and
//! B (pushed second):
//!
//! | op | u2 becomes |
//! |---|---|
//! | SKIP | u2 (operands are popped and dropped) |
//! | ADD | u2 + A (+ B) |
//! | PASS | u2 + B if A's condition holds, else u2; with only A: u2 + A if A's condition holds |
//! | BLOCK | 0 while any operand's condition holds, else u2 |
//! | OR | u2 if any operand's condition holds, else 0 |
//! | AND | u2 if every operand's condition holds, else 0 |
//! | MIN | min(u2, A, B) (documented extension) |
//! | MAX | max(u2, A, B) (documented extension) |
//!
//! The result wraps to 24 bits like every u2.

use serde::{Deserialize, Serialize};

use crate::image::{CoreImage, ImageError};
use crate::spec;
use crate::types::CxAddr;

/// How a compartment combines popped child values with its input (§2).
/// Netlists spell the variants in lower case (`join = "add"`); images
/// encode them by index, so the names do not affect the image format.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum JoinOp {
    /// Ignore the operands.
    Skip,
    /// Add the operands' values.
    Add,
    /// Add B's value (or A's, if alone) while A's condition holds.
    Pass,
    /// Silence the input while any operand's condition holds.
    Block,
    /// Let the input through while any operand's condition holds.
    Or,
    /// Let the input through while every operand's condition holds.
    And,
    /// Smallest of the input and the operands (extension).
    Min,
    /// Largest of the input and the operands (extension).
    Max,
}

/// How many stack entries a compartment pops (§2).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum StackIn {
    /// None.
    Skip,
    /// One, operand A.
    PopA,
    /// Two, operands A and B.
    PopAAndB,
}

impl StackIn {
    /// Entries popped.
    pub fn count(self) -> usize {
        match self {
            StackIn::Skip => 0,
            StackIn::PopA => 1,
            StackIn::PopAAndB => 2,
        }
    }
}

/// What a compartment pushes for its parent (§2).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum StackOut {
    /// Nothing.
    Skip,
    /// Its voltage v (before any reset) and condition.
    Push,
    /// Its current u and condition.
    PushU,
}

/// What happens when v exceeds the threshold (§2).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum ThresholdBehavior {
    /// Spike, reset v to 0, start the refractory period.
    SpikeAndReset,
    /// Never spike; pass the condition `v > vth` to the parent.
    NoSpikePassCond,
    /// As [`ThresholdBehavior::NoSpikePassCond`], and hold v at vth while it exceeds it.
    NoSpikePassCondSaturate,
}

/// One dendritic-stack entry.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct StackEntry {
    /// The child's pushed value (v or u).
    pub value: i32,
    /// The child's `v > vth` this step.
    pub cond: bool,
}

/// Joins the operands into `u2`; `ops` holds A then B. The caller wraps.
#[inline]
pub fn join(op: JoinOp, u2: i32, ops: &[StackEntry]) -> i32 {
    match op {
        JoinOp::Skip => u2,
        JoinOp::Add => ops.iter().fold(u2, |acc, e| acc.wrapping_add(e.value)),
        JoinOp::Pass => match ops {
            [a] if a.cond => u2.wrapping_add(a.value),
            [a, b] if a.cond => u2.wrapping_add(b.value),
            _ => u2,
        },
        JoinOp::Block => {
            if ops.iter().any(|e| e.cond) {
                0
            } else {
                u2
            }
        }
        JoinOp::Or => {
            if ops.iter().any(|e| e.cond) {
                u2
            } else {
                0
            }
        }
        JoinOp::And => {
            if !ops.is_empty() && ops.iter().all(|e| e.cond) {
                u2
            } else {
                0
            }
        }
        JoinOp::Min => ops.iter().fold(u2, |acc, e| acc.min(e.value)),
        JoinOp::Max => ops.iter().fold(u2, |acc, e| acc.max(e.value)),
    }
}

/// Checks at load time that every pop finds a pushed entry, that the stack
/// never grows past [`spec::STACK_DEPTH`] and that it is empty at the end of
/// the core (every pushed value has a parent).
pub fn check_stack_discipline(core: &CoreImage) -> Result<(), ImageError> {
    let mut depth = 0usize;
    for (i, cx) in core.compartments.iter().enumerate() {
        let Some(p) = core.cx_profiles.get(cx.cx_profile as usize) else {
            continue; // reported by the profile check
        };
        let el = CxAddr { core: core.addr, cx: i as u16 };
        let pops = p.stack_in.count();
        if pops > depth {
            return Err(ImageError::Invalid {
                element: el.to_string(),
                rule: format!("pops {pops} child value(s) but only {depth} were pushed before it (children must sit just before their parent)"),
            });
        }
        depth -= pops;
        if p.stack_out != StackOut::Skip {
            depth += 1;
            if depth > spec::STACK_DEPTH {
                return Err(ImageError::Invalid {
                    element: el.to_string(),
                    rule: format!("dendritic stack deeper than {}", spec::STACK_DEPTH),
                });
            }
        }
    }
    if depth != 0 {
        return Err(ImageError::Invalid {
            element: core.addr.to_string(),
            rule: format!("{depth} pushed value(s) have no parent to pop them"),
        });
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    const ON: StackEntry = StackEntry { value: 100, cond: true };
    const OFF: StackEntry = StackEntry { value: 7, cond: false };

    #[test]
    fn join_table() {
        assert_eq!(join(JoinOp::Skip, 5, &[ON]), 5);
        assert_eq!(join(JoinOp::Add, 5, &[ON, OFF]), 112);
        assert_eq!(join(JoinOp::Pass, 5, &[ON, OFF]), 12);
        assert_eq!(join(JoinOp::Pass, 5, &[OFF, ON]), 5);
        assert_eq!(join(JoinOp::Pass, 5, &[ON]), 105);
        assert_eq!(join(JoinOp::Pass, 5, &[OFF]), 5);
        assert_eq!(join(JoinOp::Block, 5, &[OFF, ON]), 0);
        assert_eq!(join(JoinOp::Block, 5, &[OFF]), 5);
        assert_eq!(join(JoinOp::Or, 5, &[OFF, ON]), 5);
        assert_eq!(join(JoinOp::Or, 5, &[OFF, OFF]), 0);
        assert_eq!(join(JoinOp::And, 5, &[ON, ON]), 5);
        assert_eq!(join(JoinOp::And, 5, &[ON, OFF]), 0);
        assert_eq!(join(JoinOp::Min, 5, &[ON, OFF]), 5);
        assert_eq!(join(JoinOp::Min, 50, &[ON, OFF]), 7);
        assert_eq!(join(JoinOp::Max, 5, &[ON, OFF]), 100);
    }
}
