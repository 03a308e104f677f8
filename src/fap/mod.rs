//! MPEG-4 facial animation parameters: the 68-FAP table, FAPU, extraction, deformation and
//! FAP files.
