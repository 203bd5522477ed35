//! MADDPG / DDPG on tch: config, networks, replay, update, evaluation. Knows `env`, never sim internals.

pub mod bench;
