# PINE network (paper sec. 2.4): fully connected, default the paper's simulation optimum 5 x 15 tanh.
hidden_layers: 5
width: 15
activation: tanh        # linear | tanh | relu | sigmoid
skip: false             # add a linear input->output path (F = MLP(x) + W x): extrapolates the linear part
inputs: paper           # paper [u,v,r,x,y,psi] | no_positions [u,v,r] | nondim [v/U, r L/U, U]
rudder: false           # append the rudder angle delta [rad] (the dataset must carry it)
history: 0              # past samples in the input window (backward rates of the velocity channels)
history_stride: 1       # samples between window points
history_frame: rates    # rates: du, dv, dr | body: du - v r, dv + u r, dr (body-frame accelerations)
outputs: prime          # prime: forces / (0.5 rho L d U^2), N / (0.5 rho L^2 d U^2), then standardized | standard: SI standardized
U_floor: 0.5            # [m/s] lower bound of U in the prime system (a ship at rest)
