# A four-channel command for quadsim, held until the next one (zero-order hold) and applied at the
# next tick boundary. Every mode ends in the seed's "+" mixer and the motor model.

# u = [collective thrust (m/s^2, mass-normalized), roll rate, pitch rate, yaw rate (rad/s, body FLU)]
uint8 MODE_RATES=0
# u = [u_c (m/s^2), u_p (N m), u_q (N m), u_r (N m * k^2)]: the seed's mixer inputs, straight in
uint8 MODE_MIXER=1
# u = [F1, F2, F3, F4]: motor thrusts (N); 1 front, 2 left, 3 back, 4 right
uint8 MODE_MOTORS=2

std_msgs/Header header
uint8 mode
float64[4] u
