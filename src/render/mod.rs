//! Pictures of states, layouts and episodes in the style of the paper's Fig. 9.
