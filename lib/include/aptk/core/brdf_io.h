// Naming a BRDF on the command line or in a file.
//
// load_brdf accepts:
//   "lambertian+ward=0.5,0.4,0.3,0.1,0.1,0.1,0.2"  a model spec with its parameter values
//   "FILE.binary"                                  a MERL table
//   "FILE.json:MATERIAL"                           a neural BRDF (neural_brdf.h); SET/MATERIAL when
//                                                  the name is in several sets
//   "FILE.h5"                                      an aptk BRDF table (/brdf), or a fit result
//                                                  with /params and a "model" attribute
//   "FILE.h5:/dataset"                             a parameter vector with a "model" attribute
//                                                  (e.g. /truth/params/<material> of a dataset)
#pragma once

#include <string>

#include "aptk/core/brdf.h"

namespace aptk {

/// Throws InputError saying which of the forms above it expected.
BrdfPtr load_brdf(const std::string& spec);

}  // namespace aptk
