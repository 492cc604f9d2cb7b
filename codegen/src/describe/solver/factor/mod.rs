//! The factorisations of the Newton system `[Phi C'; C 0]`: the Schur
//! complement `Y = C Phi^-1 C'` ([`schur`]) and a Riccati recursion over
//! the stages ([`riccati`]); both give the same exact Newton step.

mod riccati;
mod riccati_dense;
mod schur;
