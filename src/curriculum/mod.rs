//! Scenario curricula (S-SCL, A-SCL): stages, one layout for all stages, weight transfer (Eq. 20).
