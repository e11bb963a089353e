//! PNG figures: perceptual colour maps, labelled axes with units, colour bars.
