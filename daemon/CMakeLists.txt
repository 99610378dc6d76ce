# boomdampd: the control core (pure) and, later, the real-time daemon around it.
