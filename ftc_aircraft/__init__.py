"""The aircraft description shared by the services: the operating-point file as a typed object
(trim, sampled model, design information, input columns, servo descriptions, operating schedule),
the design conditions of a sampled linear model, and the servo model.

It sits above ftc_bus and below the four services, which import only these two layers."""
