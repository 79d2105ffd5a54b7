//! FE → active model (below).
