//! PPO and the AMP discriminator on burn's CPU backend, with the balancer in the loop.
//!
//! Work in progress: the crate is being filled in.
