# Sourced by the LIGGGHTS bench scripts (bench/drum_liggghts.sh, bench/dem_liggghts_states.sh):
# the part of their input decks they share. Steel balls read from bed.data (atom_style
# granular, SI units), the contact law both engines run (Hertz, tangential history, rolling
# friction `cdt`), 1 us steps, gravity along -z.
#   liggghts_steel_bed_preamble MU_R [PAIR_EXTRA]   PAIR_EXTRA is appended to pair_style
#                                                   (e.g. " torsionTorque on")
liggghts_steel_bed_preamble() {
  cat <<DECK
atom_style granular
atom_modify map array
boundary f f f
newton off
communicate single vel yes
units si
hard_particles yes
read_data bed.data
neighbor 0.0005 bin
neigh_modify delay 0
fix m1 all property/global youngsModulus peratomtype 2.0e11
fix m2 all property/global poissonsRatio peratomtype 0.28
fix m3 all property/global coefficientRestitution peratomtypepair 1 0.6
fix m4 all property/global coefficientFriction peratomtypepair 1 0.3
fix m5 all property/global coefficientRollingFriction peratomtypepair 1 $1
pair_style gran model hertz tangential history rolling_friction cdt${2:-}
pair_coeff * *
timestep 1.0e-6
fix gravi all gravity 9.81 vector 0.0 0.0 -1.0
DECK
}
